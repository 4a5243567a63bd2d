"""The measures at their edges: each bound, each side of a comparison and each input kind (no SUMO).

Written against the mutants that outlived tests/environment/test_measures.py (`.ci/mutation`):
every case is a value a changed comparison, constant or index in the formula would move.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from saint_torchrl.environment import measures

INF = float("inf")


def test_a_follower_exactly_at_the_speed_bound_is_at_speed():
    speed = np.array([[5.0, 4.99]])
    events, equipped, mainline = np.array([[True, True]]), np.array([True, True]), np.array([[True, True]])
    groups = measures.event_groups(events, speed, equipped, mainline, at_speed=5.0)
    assert (groups["at_speed"], groups["creep"]) == (1, 1)
    sums = measures.grouped_sums(np.array([[0.25, 0.5]]), speed, equipped, mainline, at_speed=5.0)
    assert (sums["at_speed"], sums["creep"]) == (0.25, 0.5)


def test_grouped_sums_take_numpy_arrays_as_the_env_passes_them():
    values = np.array([[0.1, 0.2], [0.3, 0.4]])
    sums = measures.grouped_sums(values, np.full((2, 2), 9.0), np.array([True, False]), np.ones((2, 2), bool))
    assert sums["at_speed"] == pytest.approx(1.0) and sums["creep"] == 0.0
    assert sums["equipped_mainline"] == pytest.approx(0.4) and sums["human_mainline"] == pytest.approx(0.6)


def pet_arrays(rows: int, slots: int):
    return dict(
        mainline=np.ones((rows, slots), bool),
        valid=np.ones((rows, slots), bool),
        leader_slot=np.full((rows, slots), -1, np.int32),
        gap=np.full((rows, slots), np.inf, np.float32),
        speed=np.full((rows, slots), 20.0, np.float32),
        leader_speed=np.full((rows, slots), 20.0, np.float32),
    )


def test_pet_is_float32_of_k_rows_whatever_the_slot_count():
    a = pet_arrays(4, 2)  # K = 3 sub-steps, 2 slots: no square array hides a swapped axis
    pet = measures.post_encroachment_times(**a)
    assert pet.shape == (3, 2) and pet.dtype == np.float32 and np.isinf(pet).all()


def test_a_merge_behind_a_close_leader_times_the_leader():
    a = pet_arrays(4, 3)
    a["mainline"][:3, 0] = False  # slot 0 merges at sub-step k = 2 (row 3)
    a["leader_slot"][3] = [1, -1, 0]
    a["gap"][3] = [10.0, np.inf, 30.0]  # leader 10 m ahead at 20 m/s: 0.5 s; follower 30 m behind: 1.5 s
    pet = measures.post_encroachment_times(**a)
    assert pet[2, 0] == pytest.approx(0.5)
    assert np.isinf(np.delete(pet.ravel(), 6)).all()


def test_a_slow_but_moving_partner_still_times_the_merge():
    a = pet_arrays(2, 2)
    a["mainline"][0, 0] = False  # slot 0 merges at row 1
    a["leader_slot"][1] = [-1, 0]
    a["gap"][1] = [np.inf, 0.4]
    a["speed"][1, 1] = 0.5  # the follower creeps at 0.5 m/s: 0.8 s
    assert measures.post_encroachment_times(**a)[0, 0] == pytest.approx(0.8)
    a["leader_slot"][1] = [1, -1]
    a["gap"][1] = [3.0, np.inf]
    a["leader_speed"][1, 0] = 0.5  # now a leader 3 m ahead creeping at 0.5 m/s: 6 s
    assert measures.post_encroachment_times(**a)[0, 0] == pytest.approx(6.0)


def test_stopped_partners_give_no_pet_and_divide_by_nothing():
    a = pet_arrays(2, 3)
    a["mainline"][0, 0] = False  # slot 0 merges at row 1, between two stopped vehicles
    a["leader_slot"][1] = [1, -1, 0]
    a["gap"][1] = [0.0, np.inf, 5.0]
    a["leader_speed"][1, 0] = 0.0
    a["speed"][1, 2] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a division by a zero speed warns
        pet = measures.post_encroachment_times(**a)
    assert np.isinf(pet).all()


def test_only_the_followers_of_the_changing_vehicle_are_its_partners():
    a = pet_arrays(2, 3)
    a["mainline"][0, 0] = False  # slot 0 merges at row 1 with nobody around it
    a["leader_slot"][1] = [-1, -1, 1]  # slot 2 follows slot 1 (not the merger) 2 m behind
    a["gap"][1] = [np.inf, np.inf, 2.0]
    assert np.isinf(measures.post_encroachment_times(**a)).all()


def test_a_change_needs_the_vehicle_in_its_slot_on_both_sub_steps():
    a = pet_arrays(3, 2)
    a["mainline"][:2, 0] = False  # slot 0 on the ramp at rows 0 and 1, on the mainline at row 2
    a["valid"][1, 0] = False  # ... but row 1's slot 0 was another vehicle's (or none)
    a["leader_slot"][2] = [-1, 0]
    a["gap"][2] = [np.inf, 10.0]
    assert np.isinf(measures.post_encroachment_times(**a)).all()
    a["valid"][1, 0] = True
    a["mainline"][1, 0] = True  # on the mainline since row 1: the merge is at row 1, not row 2
    a["leader_slot"][1] = [-1, 0]
    a["gap"][1] = [np.inf, 8.0]
    pet = measures.post_encroachment_times(**a)
    assert pet[0, 0] == pytest.approx(0.4) and np.isinf(pet[1]).all()


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_mean_delay_is_the_mean_time_to_pass_less_the_free_flow_time(kind):
    speed = kind([[20.0, 10.0, 0.0, 30.0]])
    mask = kind([[True, True, True, False]])
    # 600 m at 20, 10 and (floored) 1 m/s: 30, 60 and 600 s, mean 230 s; free flow at 30 m/s: 20 s
    assert measures.mean_delay(600.0, speed, mask, 30.0) == pytest.approx(210.0)
    assert measures.mean_delay(600.0, speed, mask, 30.0, floor=2.0) == pytest.approx((30 + 60 + 300) / 3 - 20)
    assert measures.mean_delay(600.0, speed, kind([[False] * 4]), 30.0) == 0.0  # an empty road


def test_mean_delay_refuses_a_floor_or_free_speed_of_zero():
    speed, mask = np.array([[10.0]]), np.array([[True]])
    for floor, free_speed in [(0.0, 30.0), (1.0, 0.0), (-1.0, 30.0)]:
        with pytest.raises(ValueError, match=f"floor and free_speed must be > 0 m/s, got {floor} and {free_speed}"):
            measures.mean_delay(100.0, speed, mask, free_speed, floor=floor)
    assert measures.mean_delay(100.0, speed, mask, 0.5, floor=0.5) == pytest.approx(10.0 - 200.0)


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_travel_time_below_one_metre_per_second_is_finite(kind):
    times = measures.travel_time(1500.0, kind([0.5, 1e-9, 0.0]))
    assert [float(t) for t in times] == [pytest.approx(3000.0), pytest.approx(1.5e9), INF]


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_time_headway_needs_a_follower_faster_than_its_floor(kind):
    # 0.1 m/s is the default floor: at it no headway, just above it one; stopped bumper to bumper: none
    headway = measures.time_headway(kind([10.0, 10.0, 0.0, 10.0]), kind([0.1, 0.5, 0.0, 2.0]))
    assert [float(h) for h in headway] == [INF, pytest.approx(20.0), INF, pytest.approx(5.0)]
    assert float(measures.time_headway(kind([10.0]), kind([2.0]), min_speed=2.0)[0]) == INF


def test_masked_mean_of_one_selected_value_is_that_value():
    values = torch.tensor([[4.0, 7.0]])
    assert measures.masked_mean(values, torch.tensor([[False, True]])).item() == 7.0
    assert float(measures.masked_mean(values.numpy(), np.array([[False, True]]))) == 7.0


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_ttc_edges(kind):
    # half a metre closing at 1 m/s: 0.5 s; level speeds bumper to bumper: not closing, undefined
    ttc = measures.time_to_collision(kind([0.5, 0.0, -1.0]), kind([11.0, 10.0, 10.0]), kind([10.0, 10.0, 10.0]))
    assert [float(t) for t in ttc] == [pytest.approx(0.5), INF, INF]


# follower, leader and gap of: closing at 8 m/s 10 m behind; not closing; closing and touching; closing
# half a metre behind; level speeds touching; slower; no leader
DRAC_CASES = dict(
    gap=[10.0, 10.0, 0.0, 0.5, 0.0, 5.0, INF],
    follower=[20.0, 5.0, 3.0, 4.0, 6.0, 5.0, 30.0],
    leader=[12.0, 8.0, 1.0, 3.0, 6.0, 9.0, float("nan")],
)


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_drac_edges_in_numpy_and_torch(kind):
    gap, follower, leader = (kind(DRAC_CASES[k]) for k in ("gap", "follower", "leader"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy warns when it divides by zero: the measure never does
        drac = measures.deceleration_rate_to_avoid_crash(gap, follower, leader)
    assert isinstance(drac, type(gap))
    assert [float(d) for d in drac] == [pytest.approx(3.2), 0.0, INF, pytest.approx(1.0), 0.0, 0.0, 0.0]


@pytest.mark.parametrize("kind", [np.asarray, torch.tensor])
def test_mdrac_edges_in_numpy_and_torch(kind):
    # TTC 3 s closing at 8 m/s: 0.5 * 8 / (3 - 1) = 2; TTC at the reaction time: inf; TTC 2 s at 2 m/s: 1;
    # not closing (a stale finite TTC, or level speeds): 0; no TTC: 0
    ttc = kind([3.0, 1.0, 2.0, 4.0, 0.5, INF])
    follower, leader = kind([20.0, 20.0, 6.0, 5.0, 6.0, 20.0]), kind([12.0, 12.0, 4.0, 8.0, 6.0, 12.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero (at TTC = reaction time) either
        mdrac = measures.modified_drac(ttc, follower, leader, 1.0)
    assert isinstance(mdrac, type(ttc))
    assert [float(m) for m in mdrac] == [pytest.approx(2.0), INF, pytest.approx(1.0), 0.0, 0.0, 0.0]


def test_random_traffic_measures_alike_in_numpy_and_torch():
    rng = np.random.default_rng(1)
    gap = rng.uniform(-1, 30, (6, 40)).astype(np.float32)
    gap[rng.random(gap.shape) < 0.2] = np.inf
    follower = rng.uniform(0, 30, gap.shape).astype(np.float32)
    leader = np.where(np.isfinite(gap), rng.uniform(0, 30, gap.shape), np.nan).astype(np.float32)
    ttc = measures.time_to_collision(gap, follower, leader)
    as_torch = [torch.from_numpy(a) for a in (gap, follower, leader, ttc)]
    torch.testing.assert_close(
        torch.from_numpy(measures.deceleration_rate_to_avoid_crash(gap, follower, leader)),
        measures.deceleration_rate_to_avoid_crash(*as_torch[:3]),
    )
    torch.testing.assert_close(
        torch.from_numpy(measures.modified_drac(ttc, follower, leader, 1.0)),
        measures.modified_drac(as_torch[3], as_torch[1], as_torch[2], 1.0),
    )


def test_hard_braking_needs_a_positive_threshold():
    with pytest.raises(ValueError, match="a deceleration > 0 m/s"):
        measures.hard_braking(torch.tensor([-4.0]), 0.0)
    assert measures.hard_braking(torch.tensor([-0.6, -0.4]), 0.5).tolist() == [True, False]
