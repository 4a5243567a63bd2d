"""The traffic meter on crafted interval records: every key and feature is what its name says (no SUMO)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from saint_torchrl.environment.sumo import IntervalRecord
from saint_torchrl.environment.traffic import (
    DECISION_COUNT_KEYS,
    DECISION_FLOAT_KEYS,
    FEATURES,
    STEP_FLAG_KEYS,
    STEP_FLOAT_KEYS,
    TRAFFIC_SCHEMA,
    TrafficMeter,
    _in_order,
)


def meter() -> TrafficMeter:
    return TrafficMeter(
        decision_interval=1.0,
        segment_length=1000.0,
        congested_speed=10.0,
        speed_limit=30.0,
        lane_km=(3.0, 0.5),
        ramp_length=360.0,
    )


def record() -> IntervalRecord:
    """Two sub-steps, three slots: a mainline follower closing on its mainline leader, one ramp car."""
    rec = IntervalRecord(2, 4)
    rec.used = 3
    rec.role[:, :3] = [0, 0, 1]
    rec.speed[:, :3] = [[20.0, 25.0, 10.0], [20.0, 24.0, 12.0]]
    rec.accel[:, :3] = [[0.5, -1.0, 2.0], [0.0, -1.0, 1.0]]
    rec.gap[:, 1] = [2.0, 1.5]  # slot 1 follows slot 0, inside the 2.5 m near-collision gap
    rec.leader_speed[:, 1] = rec.speed[:, 0]
    rec.collisions[:] = [0, 1]
    rec.equipped_collisions = 1
    rec.arrivals[:] = [2, 0]
    rec.equipped[:3] = [False, True, False]
    rec.length[:3] = [4.0, 5.0, 4.5]
    rec.sigma[:3] = [0.5, 0.0, 0.5]
    rec.serial[:3] = [7, 8, 9]
    return rec


def test_every_key_holds_what_its_name_says():
    traffic, observation = meter().measure(record(), ttc_threshold=3.0, gap=5.0)
    assert list(traffic.keys()) == list(TRAFFIC_SCHEMA)  # schema order
    assert torch.equal(traffic["speed"][:, :3], torch.tensor([[20.0, 25.0, 10.0], [20.0, 24.0, 12.0]]))
    assert torch.equal(traffic["accel"][:, :3], torch.tensor([[0.5, -1.0, 2.0], [0.0, -1.0, 1.0]]))
    assert torch.equal(traffic["gap"][:, 1], torch.tensor([2.0, 1.5]))
    assert torch.isinf(traffic["gap"][:, [0, 2, 3]]).all()
    assert torch.allclose(traffic["time_to_collision"][:, 1], torch.tensor([2.0 / 5.0, 1.5 / 4.0]))
    assert torch.equal(traffic["leader_speed"][:, 1], torch.tensor([20.0, 20.0]))
    assert torch.equal(traffic["near_collision"][:, :3], torch.tensor([[False, True, False]] * 2))
    assert torch.equal(traffic["valid"][:, :4], torch.tensor([[True, True, True, False]] * 2))
    assert torch.equal(traffic["mainline"][:, :3], torch.tensor([[True, True, False]] * 2))
    assert traffic["vehicle"].tolist() == [7, 8, 9, -1]
    assert int(traffic["near_collisions"]) == 2 and int(traffic["collisions"]) == 1
    assert int(traffic["equipped_collisions"]) == 1
    assert int(traffic["vehicles"]) == 3 and int(traffic["arrivals"]) == 2
    assert float(traffic["mean_speed"]) == pytest.approx((20 + 25 + 10 + 20 + 24 + 12) / 6)
    assert float(traffic["mean_abs_accel"]) == pytest.approx((0.5 + 1 + 2 + 0 + 1 + 1) / 6)
    assert float(traffic["travel_time"]) == pytest.approx(1000.0 / ((20 + 25 + 20 + 24) / 4))
    assert float(traffic["congested_travel_time"]) == pytest.approx(100.0)
    paces = [1 / 20, 1 / 25, 1 / 10, 1 / 20, 1 / 24, 1 / 12]  # every vehicle, the ramp car's too
    assert float(traffic["segment_delay"]) == pytest.approx(1000.0 * sum(paces) / 6 - 1000.0 / 30, rel=1e-5)
    assert float(traffic["congested_delay"]) == pytest.approx(100.0 - 1000.0 / 30)
    feature = dict(zip(FEATURES, observation.tolist()))
    assert feature["mainline_density"] == pytest.approx(2 / 3.0 / 200)
    assert feature["non_mainline_density"] == pytest.approx(1 / 0.5 / 200)
    assert feature["mainline_speed"] == pytest.approx(22.0 / 30)
    assert feature["non_mainline_speed"] == pytest.approx(12.0 / 30)
    assert feature["min_gap"] == pytest.approx(1.5 / 25)
    assert feature["length"] == pytest.approx(4.5 / 5)
    assert feature["ramp_length"] == pytest.approx(0.36)
    assert feature["ttc_threshold"] == pytest.approx(0.3) and feature["gap"] == pytest.approx(0.2)


def test_the_groups_cover_the_schema_once():
    groups = STEP_FLOAT_KEYS + STEP_FLAG_KEYS + DECISION_FLOAT_KEYS + DECISION_COUNT_KEYS
    assert len(set(groups)) == len(groups)
    slot_keys = {key for key, (kind, _, _) in TRAFFIC_SCHEMA.items() if kind == "slot"}
    assert set(groups) | slot_keys == set(TRAFFIC_SCHEMA)


def test_a_value_computed_for_a_key_the_schema_lacks_is_refused():
    with pytest.raises(KeyError, match="schema has"):
        _in_order({"speed": np.zeros(1), "sped": np.zeros(1)}, ("speed", "accel"), "step floats")


def test_the_surrogate_measures_of_a_crafted_interval():
    traffic, _ = meter().measure(record(), ttc_threshold=3.0, gap=5.0)
    # slot 1 closes on slot 0: dv = 5 then 4 m/s at 2.0 and 1.5 m from it
    assert traffic["drac"][:, 1].tolist() == pytest.approx([0.5 * 25 / 2.0, 0.5 * 16 / 1.5])
    ttc = traffic["time_to_collision"][:, 1]
    assert (ttc <= 1.0).all() and torch.isinf(traffic["mdrac"][:, 1]).all()  # no time to react: inf
    assert (traffic["drac"][:, [0, 2]] == 0).all() and (traffic["mdrac"][:, [0, 2]] == 0).all()
    assert traffic["time_headway"][:, 1].tolist() == pytest.approx([2.0 / 25, 1.5 / 24])
    assert torch.isinf(traffic["time_headway"][:, [0, 2]]).all()
    # TET: both sub-steps of slot 1 have TTC <= 1.5 s, 0.5 s each (1 s interval, 2 sub-steps)
    assert traffic["tet"].tolist() == pytest.approx([0.0, 1.0, 0.0, 0.0])
    assert float(traffic["tit"][1]) == pytest.approx(0.5 * float((1.5 - ttc).sum()))
    assert float(traffic["tet_total"]) == pytest.approx(1.0) and float(traffic["tit_total"]) == float(traffic["tit"][1])
    # exceedances: DRAC 6.25 and 5.33 > 3 m/s^2 twice, MDRAC inf twice, no deceleration beyond 3 m/s^2
    assert int(traffic["drac_exceedances"]) == 2 and int(traffic["mdrac_exceedances"]) == 2
    assert int(traffic["hard_brakings"]) == 0
    assert torch.isinf(traffic["post_encroachment_time"]).all() and int(traffic["pet_conflicts"]) == 0


def test_a_merge_at_an_interval_boundary_has_its_pet():
    """The ramp car of the first interval enters the mainline at the next one's first sub-step."""
    m = meter()
    first = record()
    m.measure(first, ttc_threshold=3.0, gap=5.0)
    second = record()
    second.role[:, :3] = [0, 0, 0]  # slot 2 (serial 9, the same vehicle) is now on the mainline
    second.leader_slot[:, 2] = 1  # behind slot 1, 12 m back at 12 m/s
    second.gap[:, 2] = 12.0
    second.leader_speed[:, 2] = second.speed[:, 1]
    second.leader_slot[:, 0] = 2  # and slot 0 follows it 8 m back at 20 m/s
    second.gap[:, 0] = 8.0
    second.leader_speed[:, 0] = second.speed[:, 2]
    traffic, _ = m.measure(second, ttc_threshold=3.0, gap=5.0)
    pet = traffic["post_encroachment_time"]
    assert float(pet[0, 2]) == pytest.approx(min(12.0 / 25.0, 8.0 / 20.0))
    assert int(torch.isfinite(pet).sum()) == 1 and int(traffic["pet_conflicts"]) == 1
    # the same change by another vehicle in the slot (a new serial) is no merge
    m.reset()
    m.measure(record(), ttc_threshold=3.0, gap=5.0)
    second.serial[2] = 10
    traffic, _ = m.measure(second, ttc_threshold=3.0, gap=5.0)
    assert torch.isinf(traffic["post_encroachment_time"]).all()


def test_stricter_thresholds_count_more():
    from saint_torchrl.environment.safety import SafetyThresholds

    loose = meter()
    strict = dataclasses.replace(meter(), thresholds=SafetyThresholds(ttc_exposure=0.1, drac=6.0))
    a, _ = loose.measure(record(), ttc_threshold=3.0, gap=5.0)
    b, _ = strict.measure(record(), ttc_threshold=3.0, gap=5.0)
    assert float(b["tet_total"]) < float(a["tet_total"]) and int(b["drac_exceedances"]) == 1
