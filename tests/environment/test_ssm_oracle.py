"""Our TTC against SUMO's own SSM device, an oracle nobody here wrote: the same follower-leader pairs agree."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment import measures
from saint_torchrl.environment.sumo import SumoSimulation
from saint_torchrl.reproduction import ConstantActions, play_episode


def ssm_simulation(path):
    class WithSSM(SumoSimulation):
        """SUMO with the SSM device on every vehicle; records (time, follower, leader, our TTC) each step."""

        def __init__(self, *args, **kwargs):
            ssm = ["--device.ssm.probability", "1", "--device.ssm.measures", "TTC", "--device.ssm.file", str(path)]
            ssm += ["--device.ssm.trajectories", "true", "--precision", "6"]
            super().__init__(*args, **{**kwargs, "extra_args": (*kwargs.get("extra_args", ()), *ssm)})
            self.ours: dict[tuple[float, str, str], float] = {}

        def run_interval(self, record) -> None:  # one sub-step per decision in this test
            super().run_interval(record)
            api, now = self.api, round(self.time, 1)
            ttc = measures.time_to_collision(record.gap[0], record.speed[0], record.leader_speed[0])
            for follower, values in api.vehicle.getAllSubscriptionResults().items():
                leader = values[0x68][0]
                if leader in self._slot_of and math.isfinite(ttc[self._slot_of[follower]]):
                    self.ours[now, follower, leader] = float(ttc[self._slot_of[follower]])

    return WithSSM


def ssm_ttc(path) -> dict[tuple[float, str, str], float]:
    """(time, ego, foe) -> TTC from SSM's conflict trajectories (ego following foe)."""
    out = {}
    for conflict in ET.parse(path).getroot().iter("conflict"):
        times = conflict.find("timeSpan").get("values").split()
        ttcs = conflict.find("TTCSpan").get("values").split()
        for t, value in zip(times, ttcs):
            if value != "NA":
                # SSM stamps a step's values one step earlier than libsumo's getTime() after that step
                out[round(float(t) + 0.1, 1), conflict.get("ego"), conflict.get("foe")] = float(value)
    return out


def test_our_ttc_equals_sumo_ssm_for_the_same_pairs(tmp_path):
    path = tmp_path / "ssm.xml"
    env = SumoHighwayEnv(
        "onramp",
        penetration_rate=0.2,
        merge_inflow=2000.0,  # heavy merging: many close follower-leader pairs to compare
        seed=3,
        episode_length=90.0,
        decision_interval=0.1,
        backend=ssm_simulation(path),
    )
    try:
        for _ in play_episode(env, ConstantActions(gap=3.0)):
            pass
        ours = env.simulation.ours
    finally:
        env.close()  # SSM writes its file when SUMO closes
    theirs = ssm_ttc(path)
    # TTC* is at most 10 s: compare up to 100 s, where a closing speed of 0.01 m/s or more keeps
    # the float32 error of the env's arrays (relative 1e-5 on speeds) far below the tolerance
    shared = sorted(key for key in set(ours) & set(theirs) if ours[key] <= 100.0)
    assert len(shared) > 200, "too few pairs to compare: a denser episode is needed"
    ours_, theirs_ = np.array([ours[key] for key in shared]), np.array([theirs[key] for key in shared])
    agree = np.isclose(ours_, theirs_, rtol=1e-4, atol=1e-3)
    assert agree.all(), [(key, ours[key], theirs[key]) for key, ok in zip(shared, agree) if not ok][:5]
