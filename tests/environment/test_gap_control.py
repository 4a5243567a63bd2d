"""The ACC action really sets the gap: an equipped platoon settles to the commanded gap."""

from __future__ import annotations

import pytest
import torch
from conftest import MAPPING

from saint_torchrl import AccVehicle, Scenario, SumoHighwayEnv

TOLERANCE = 0.3  # m, on 95 % of steady following samples


@pytest.mark.parametrize("gap", [3, 10, 20])
def test_equipped_platoon_settles_to_the_commanded_gap(road_net, gap):
    # Single-lane 3 km road, every vehicle equipped: faster vehicles catch up with
    # slower ones and follow them at steady speed.
    scenario = Scenario.from_network(road_net, MAPPING, name="road")
    env = SumoHighwayEnv(
        scenario,
        penetration_rate=1.0,
        seed=1,
        merge_inflow=0.0,
        mainline_inflow=1500.0,
        episode_length=150.0,
        max_vehicles=300,
    )
    headway = AccVehicle().time_headway
    errors = []
    try:
        td = env.reset()
        td["acc", "action"] = torch.tensor(gap - 1)  # gap = action + 1 m
        td["ttc", "action"] = torch.tensor(8)
        for decision in range(150):
            td = env.step(td)
            traffic = td["next", "traffic"]
            if decision >= 90:  # the platoons have formed
                speed, accel = traffic["speed"], traffic["accel"]
                steady = (
                    traffic["valid"]
                    & torch.isfinite(traffic["gap"])
                    & (speed > 5)
                    & (speed < scenario.speed_limit - 0.5)  # not just cruising at the limit
                    & (accel.abs() < 0.02)
                    & ((speed - traffic["leader_speed"]).abs() < 0.02)
                )
                errors.append((traffic["gap"] - (gap + headway * speed))[steady])
            td = td["next"].exclude("traffic").update({"acc": td["acc"], "ttc": td["ttc"]})
    finally:
        env.close()
    errors = torch.cat(errors)
    assert errors.numel() > 1000
    assert errors.abs().quantile(0.95).item() < TOLERANCE
