"""A leader inside a junction: the gap comes from positions, not from SUMO's clamped leader distance."""

from __future__ import annotations

import math

import pytest

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo import SumoSimulation
from saint_torchrl.reproduction import ConstantActions, play_episode


class ClampWatch(SumoSimulation):
    """Records, at each interval's last sub-step, the followers whose leader's front is in a junction."""

    seen: list[tuple[float, float, float]]  # (gap the env recorded, gap from positions, follower's minGap)

    def run_interval(self, record) -> None:
        super().run_interval(record)
        self.seen = getattr(self, "seen", [])
        api = self.api
        for follower, values in api.vehicle.getAllSubscriptionResults().items():
            leader, distance = values[0x68]
            if not leader or distance != 0.0 or not api.vehicle.getLaneID(leader).startswith(":"):
                continue
            (fx, fy), (lx, ly) = api.vehicle.getPosition(follower), api.vehicle.getPosition(leader)
            truth = math.hypot(lx - fx, ly - fy) - api.vehicle.getLength(leader)
            self.seen.append((float(record.gap[-1, self._slot_of[follower]]), truth, api.vehicle.getMinGap(follower)))


def test_a_follower_behind_a_leader_in_a_junction_gets_its_real_gap():
    # equipped vehicles holding 11 m queue at the roundabout's entries, their leaders half inside the ring
    # (SUMO's own ACC, whose queues at seed 1 put the situation in the first minute)
    env = SumoHighwayEnv(
        "roundabout", penetration_rate=0.4, seed=1, episode_length=60.0, backend=ClampWatch, acc_vehicle="sumo-default"
    )
    try:
        for _ in play_episode(env, ConstantActions(gap=11.0)):
            pass
        seen = env.simulation.seen
    finally:
        env.close()
    assert seen, "the situation did not arise: pick another seed"
    for recorded, truth, _ in seen:
        assert recorded == pytest.approx(truth, abs=1e-4)
    assert any(truth < min_gap - 1.0 for _, truth, min_gap in seen)  # the clamp would have reported min_gap
