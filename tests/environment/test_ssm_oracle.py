"""Our surrogate safety measures against SUMO's own SSM device, an oracle nobody here wrote.

For the same follower-leader pairs and times, our TTC and DRAC equal SSM's, and MDRAC equals
SSM's wherever its formula is defined (TTC above the reaction time); where the definitions
differ the test asserts the difference they predict: with TTC at or below the reaction time
SSM applies 0.5 dv / (TTC - prt) as it stands (a negative deceleration), ours is +inf (no
braking after the reaction avoids the crash). PET: SSM scores PET only in a junction's
conflict areas (crossing or merging links), and our merges and diverges are lane changes
(the acceleration lane, the off-ramp's and the roundabout's turns), so SSM reports no PET on
them while ours measures each merge (docs/guide/safety.md).
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment import measures
from saint_torchrl.environment.safety import SafetyThresholds
from saint_torchrl.environment.sumo import SumoSimulation
from saint_torchrl.reproduction import ConstantActions, play_episode

REACTION_TIME = SafetyThresholds().reaction_time  # SSM's --device.ssm.mdrac.prt default, 1 s
SPANS = {"TTC": "TTCSpan", "DRAC": "DRACSpan", "MDRAC": "MDRACSpan"}


def ssm_simulation(path):
    class WithSSM(SumoSimulation):
        """SUMO with the SSM device on every vehicle; records (time, follower, leader) -> our arrays each step."""

        def __init__(self, settings, **kwargs):
            ssm = ["--device.ssm.probability", "1", "--device.ssm.measures", "TTC DRAC MDRAC PET"]
            ssm += ["--device.ssm.file", str(path), "--device.ssm.trajectories", "true", "--precision", "6"]
            super().__init__(dataclasses.replace(settings, extra_args=(*settings.extra_args, *ssm)), **kwargs)
            self.ours: dict[tuple[float, str, str], dict[str, float]] = {}

        def run_interval(self, record) -> None:  # one sub-step per decision in this test
            super().run_interval(record)
            api, now = self.api, round(self.time, 1)
            gap, speed, leader_speed = record.gap[0], record.speed[0], record.leader_speed[0]
            ttc = measures.time_to_collision(gap, speed, leader_speed)
            values = dict(
                TTC=ttc,
                DRAC=measures.deceleration_rate_to_avoid_crash(gap, speed, leader_speed),
                MDRAC=measures.modified_drac(ttc, speed, leader_speed, REACTION_TIME),
            )
            for follower, subscribed in api.vehicle.getAllSubscriptionResults().items():
                leader = subscribed[0x68][0]
                slot = self._slot_of[follower]
                if leader in self._slot_of and math.isfinite(ttc[slot]):
                    self.ours[now, follower, leader] = {name: float(v[slot]) for name, v in values.items()}

    return WithSSM


def ssm_spans(path) -> tuple[dict[str, dict[tuple[float, str, str], float]], list[str]]:
    """measure -> (time, ego, foe) -> SSM's value (ego following foe), and every PET value SSM reported."""
    out: dict[str, dict] = {name: {} for name in SPANS}
    pets = []
    for conflict in ET.parse(path).getroot().iter("conflict"):
        times = conflict.find("timeSpan").get("values").split()
        for name, span in SPANS.items():
            for t, value in zip(times, conflict.find(span).get("values").split()):
                if value != "NA":
                    # SSM stamps a step's values one step earlier than libsumo's getTime() after that step
                    out[name][round(float(t) + 0.1, 1), conflict.get("ego"), conflict.get("foe")] = float(value)
        pets += [pet.get("value") for pet in conflict.iter("PET")]
    return out, pets


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("ssm") / "ssm.xml"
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
        our_pets = [
            td["next", "traffic", "post_encroachment_time"] for td, _ in play_episode(env, ConstantActions(3.0))
        ]
        ours = env.simulation.ours
    finally:
        env.close()  # SSM writes its file when SUMO closes
    theirs, their_pets = ssm_spans(path)
    return ours, theirs, torch.cat([p.reshape(-1) for p in our_pets]), their_pets


def shared_pairs(ours, theirs, name, keep=lambda value: True):
    shared = sorted(key for key in set(ours) & set(theirs[name]) if keep(ours[key]))
    assert len(shared) > 200, "too few pairs to compare: a denser episode is needed"
    return np.array([ours[key][name] for key in shared]), np.array([theirs[name][key] for key in shared]), shared


def assert_agree(ours_, theirs_, shared, rtol, atol):
    agree = np.isclose(ours_, theirs_, rtol=rtol, atol=atol)
    assert agree.all(), [(key, a, b) for key, a, b, ok in zip(shared, ours_, theirs_, agree) if not ok][:5]


def test_our_ttc_equals_sumo_ssm_for_the_same_pairs(episode):
    ours, theirs, _, _ = episode
    # TTC* is at most 10 s: compare up to 100 s, where a closing speed of 0.01 m/s or more keeps
    # the float32 error of the env's arrays (relative 1e-5 on speeds) far below the tolerance
    a, b, shared = shared_pairs(ours, theirs, "TTC", lambda value: value["TTC"] <= 100.0)
    assert_agree(a, b, shared, rtol=1e-4, atol=1e-3)


def test_our_drac_equals_sumo_ssm_for_the_same_pairs(episode):
    ours, theirs, _, _ = episode
    a, b, shared = shared_pairs(ours, theirs, "DRAC", lambda value: value["TTC"] <= 100.0)
    assert (a > 1.0).sum() > 50, "too few pairs braking hard to avoid a crash: the test sees only the easy cases"
    # DRAC grows with dv^2: the float32 speeds' relative error doubles, far below 1e-3
    assert_agree(a, b, shared, rtol=1e-3, atol=1e-3)


def test_our_mdrac_equals_sumo_ssm_where_both_define_it_and_differs_as_predicted_elsewhere(episode):
    ours, theirs, _, _ = episode
    a, b, shared = shared_pairs(ours, theirs, "MDRAC", lambda value: REACTION_TIME + 0.05 < value["TTC"] <= 100.0)
    assert_agree(a, b, shared, rtol=1e-3, atol=1e-3)
    late = [key for key in set(ours) & set(theirs["MDRAC"]) if 0 < ours[key]["TTC"] < REACTION_TIME - 0.05]
    assert len(late) > 20, "too few pairs closer than the reaction time to see the difference"
    assert all(math.isinf(ours[key]["MDRAC"]) for key in late)  # ours: no braking after the reaction helps
    assert all(theirs["MDRAC"][key] < 0 for key in late)  # SSM: the formula as it stands, negative


def test_ssm_reports_no_pet_on_our_lane_change_merges_while_we_measure_each(episode):
    _, _, our_pets, their_pets = episode
    assert len(their_pets) > 50 and set(their_pets) == {"NA"}  # SSM: no junction conflict area, no PET
    finite = our_pets[torch.isfinite(our_pets)]
    assert len(finite) > 10 and (finite > 0).all()  # ours: merges onto the mainline, each with its PET
