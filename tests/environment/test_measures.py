"""Pure measures on hand-computed cases (no SUMO)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from saint_torchrl.environment import measures

INF = float("inf")
NAN = float("nan")


def test_ttc_closing_in():
    # gap 20 m, follower 30 m/s, leader 25 m/s -> 20 / 5 = 4 s
    ttc = measures.time_to_collision(torch.tensor([20.0]), torch.tensor([30.0]), torch.tensor([25.0]))
    assert ttc.item() == pytest.approx(4.0)


def test_ttc_undefined_when_not_faster_or_no_leader():
    gap = torch.tensor([10.0, 10.0, INF, 10.0])
    follower = torch.tensor([20.0, 25.0, 30.0, 30.0])
    leader = torch.tensor([20.0, 30.0, NAN, NAN])
    ttc = measures.time_to_collision(gap, follower, leader)
    assert torch.isinf(ttc).all()


def test_ttc_overlap_is_zero():
    ttc = measures.time_to_collision(torch.tensor([-0.5]), torch.tensor([10.0]), torch.tensor([5.0]))
    assert ttc.item() == 0.0


def test_near_collision_needs_small_gap_and_closing():
    gap = torch.tensor([2.0, 2.0, 3.0, 2.49, 2.5])
    follower = torch.tensor([20.0, 19.0, 25.0, 10.0, 30.0])
    leader = torch.tensor([19.0, 19.0, 20.0, 9.99, 10.0])
    flags = measures.near_collision(gap, follower, leader)
    assert flags.tolist() == [True, False, False, True, False]


def test_near_collision_threshold_is_configurable():
    flags = measures.near_collision(torch.tensor([4.0]), torch.tensor([2.0]), torch.tensor([1.0]), threshold=5.0)
    assert flags.item()


def test_time_headway():
    headway = measures.time_headway(torch.tensor([30.0, 5.0, INF]), torch.tensor([15.0, 0.0, 20.0]))
    assert headway[0].item() == pytest.approx(2.0)
    assert math.isinf(headway[1].item()) and math.isinf(headway[2].item())


def test_jerk_over_interval():
    # from +2.6 to -2.6 m/s^2 in 1 s: 5.2 m/s^3, the paper's bound (5.2^2 = 27.04)
    assert measures.jerk(torch.tensor(2.6), torch.tensor(-2.6), 1.0).item() == pytest.approx(-5.2)
    assert measures.jerk(torch.tensor(0.0), torch.tensor(1.0), 2.0).item() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="interval"):
        measures.jerk(torch.tensor(0.0), torch.tensor(1.0), 0.0)


def test_masked_mean():
    values = torch.tensor([[1.0, 100.0], [3.0, 5.0]])
    mask = torch.tensor([[True, False], [True, True]])
    assert measures.masked_mean(values, mask).item() == pytest.approx(3.0)
    assert measures.masked_mean(values, torch.zeros_like(mask)).item() == 0.0


def test_density_and_travel_time():
    # 45 vehicles on 3 lanes x 1.5 km = 4.5 lane-km -> 10 veh/km/lane
    assert measures.density(45, 4.5) == pytest.approx(10.0)
    with pytest.raises(ValueError, match="lane_length_km"):
        measures.density(1, 0.0)
    # 1500 m at 25 m/s -> 60 s; standstill -> inf
    times = measures.travel_time(1500.0, torch.tensor([25.0, 0.0]))
    assert times[0].item() == pytest.approx(60.0) and math.isinf(times[1].item())


def test_near_collision_events_count_rises_across_intervals():
    first = torch.tensor([[1, 0, 1], [1, 0, 0], [0, 1, 1]], dtype=torch.bool)  # [K=3 sub-steps, 3 slots]
    assert measures.onsets(first).sum() == 4  # slot 0 once, slot 1 once, slot 2 twice
    second = torch.tensor([[1, 1, 0], [1, 0, 0]], dtype=torch.bool)
    # slots 1 and 2 were flagged at the end of the first interval: slot 1 goes on, slot 0 rises
    assert measures.onsets(second, first[-1]).tolist() == [[True, False, False], [False, False, False]]


def test_numpy_arrays_measure_as_tensors_do():
    # the env measures with numpy, rewards and tests with torch: one definition, both kinds
    import numpy as np

    rng = np.random.default_rng(0)
    gap = rng.uniform(-1, 30, (10, 50)).astype(np.float32)
    gap[rng.random(gap.shape) < 0.2] = np.inf  # no leader
    follower = rng.uniform(0, 30, gap.shape).astype(np.float32)
    leader = np.where(np.isfinite(gap), rng.uniform(0, 30, gap.shape), np.nan).astype(np.float32)
    mask = rng.random(gap.shape) < 0.7
    as_torch = [torch.from_numpy(a) for a in (gap, follower, leader)]
    for name in ("time_to_collision", "near_collision"):
        expected = getattr(measures, name)(*as_torch)
        actual = getattr(measures, name)(gap, follower, leader)
        assert isinstance(actual, np.ndarray), name
        torch.testing.assert_close(torch.from_numpy(actual), expected, msg=name)
    torch.testing.assert_close(
        torch.from_numpy(measures.time_headway(gap, follower)), measures.time_headway(as_torch[0], as_torch[1])
    )
    expected_mean = measures.masked_mean(as_torch[1], torch.from_numpy(mask))
    assert float(measures.masked_mean(follower, mask)) == pytest.approx(float(expected_mean), rel=1e-6)
    assert float(measures.masked_mean(follower, np.zeros_like(mask))) == 0.0
    speeds = np.array([0.0, 12.5], np.float32)
    torch.testing.assert_close(
        torch.from_numpy(measures.travel_time(1500.0, speeds)), measures.travel_time(1500.0, torch.from_numpy(speeds))
    )


@settings(max_examples=60, deadline=None)
@given(
    steps=st.integers(1, 6),
    slots=st.integers(1, 8),
    seed=st.integers(0, 2**16),
    at_speed=st.floats(0.0, 30.0),
)
def test_event_groups_split_every_event_once(steps, slots, seed, at_speed):
    generator = torch.Generator().manual_seed(seed)
    events = torch.rand(steps, slots, generator=generator) < 0.4
    speed = torch.rand(steps, slots, generator=generator) * 30.0
    equipped = torch.rand(slots, generator=generator) < 0.5
    mainline = torch.rand(steps, slots, generator=generator) < 0.7
    groups = measures.event_groups(events, speed, equipped, mainline, at_speed)
    total = int(events.sum())
    assert tuple(groups) == measures.EVENT_GROUPS
    assert groups["at_speed"] + groups["creep"] == total
    assert sum(groups[g] for g in measures.EVENT_GROUPS[2:]) == total
    assert groups["at_speed"] == int((events & (speed >= at_speed)).sum())
    assert groups["equipped_mainline"] + groups["equipped_non_mainline"] == int((events & equipped).sum())
    numpy_groups = measures.event_groups(events.numpy(), speed.numpy(), equipped.numpy(), mainline.numpy(), at_speed)
    assert numpy_groups == groups  # the env measures with numpy, the harness with tensors


# --- the surrogate safety measures (docs/guide/safety.md) -----------------------------------


def test_drac_is_half_the_closing_speed_squared_over_the_gap():
    # 0.5 * (20 - 12)^2 / 10 = 3.2 m/s^2; not closing -> 0; overlap while closing -> inf; no leader -> 0
    drac = measures.deceleration_rate_to_avoid_crash(
        torch.tensor([10.0, 10.0, 0.0, INF]), torch.tensor([20.0, 5.0, 3.0, 30.0]), torch.tensor([12.0, 8.0, 1.0, NAN])
    )
    assert drac.tolist() == pytest.approx([3.2, 0.0, INF, 0.0])


def test_mdrac_brakes_after_the_reaction_time():
    # 0.5 * 8 / (3 - 1) = 2; TTC 0.5 <= 1 s: unavoidable, inf; not closing -> 0
    ttc = torch.tensor([3.0, 0.5, 1.0, INF])
    mdrac = measures.modified_drac(ttc, torch.tensor([20.0, 20.0, 20.0, 5.0]), torch.tensor([12.0] * 3 + [8.0]), 1.0)
    assert mdrac.tolist() == pytest.approx([2.0, INF, INF, 0.0])
    # with no reaction time MDRAC is 0.5 dv / TTC, which is DRAC (TTC = gap / dv)
    gap, follower, leader = torch.tensor([10.0, 30.0]), torch.tensor([20.0, 25.0]), torch.tensor([12.0, 24.0])
    ttc = measures.time_to_collision(gap, follower, leader)
    assert torch.allclose(
        measures.modified_drac(ttc, follower, leader, 0.0),
        measures.deceleration_rate_to_avoid_crash(gap, follower, leader),
    )
    with pytest.raises(ValueError, match="reaction_time must be >= 0 s"):
        measures.modified_drac(ttc, follower, leader, -1.0)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(0.0, 50.0), min_size=1, max_size=30),
    st.floats(0.1, 10.0),
)
def test_tet_and_tit_integrate_the_ttc_below_the_threshold(ttcs, threshold):
    ttc = torch.tensor(ttcs, dtype=torch.float64)
    exposed, shortfall = measures.ttc_exposure(ttc, threshold)
    assert torch.equal(exposed, ttc <= threshold)
    assert (shortfall >= 0).all() and (shortfall <= threshold).all()
    assert torch.allclose(shortfall, torch.clamp(threshold - ttc, min=0.0))
    # a higher threshold never exposes less
    more, _ = measures.ttc_exposure(ttc, threshold * 2)
    assert (more | ~exposed).all()


def test_tet_never_counts_an_undefined_ttc():
    exposed, shortfall = measures.ttc_exposure(torch.tensor([INF, 1.0]), 1.5)
    assert exposed.tolist() == [False, True] and shortfall.tolist() == [0.0, 0.5]
    with pytest.raises(ValueError, match="threshold must be > 0 s"):
        measures.ttc_exposure(torch.tensor([1.0]), 0.0)


def test_hard_braking_is_beyond_the_threshold_magnitude():
    assert measures.hard_braking(torch.tensor([-4.5, -3.0, -2.9, 2.0]), 3.0).tolist() == [True, False, False, False]
    with pytest.raises(ValueError, match="a deceleration > 0 m/s"):
        measures.hard_braking(torch.tensor([-4.0]), -3.0)


def pet_arrays(rows: int, slots: int):
    import numpy as np

    return dict(
        mainline=np.zeros((rows, slots), bool),
        valid=np.ones((rows, slots), bool),
        leader_slot=np.full((rows, slots), -1, np.int32),
        gap=np.full((rows, slots), np.inf, np.float32),
        speed=np.full((rows, slots), 20.0, np.float32),
        leader_speed=np.full((rows, slots), 20.0, np.float32),
    )


def test_pet_of_a_merge_is_the_tighter_side():
    a = pet_arrays(3, 3)
    a["mainline"][:, 1:] = True
    a["mainline"][2, 0] = True  # slot 0 merges at the second sub-step (row 2)
    a["leader_slot"][2] = [1, -1, 0]  # between slot 1 (ahead) and slot 2 (behind)
    a["gap"][2] = [30.0, np.inf, 10.0]
    a["leader_speed"][2, 0] = 15.0
    pet = measures.post_encroachment_times(**a)
    assert pet.shape == (2, 3)
    assert pet[1, 0] == pytest.approx(min(30.0 / 15.0, 10.0 / 20.0))
    assert np.isinf(np.delete(pet.ravel(), 3)).all()  # only the merging vehicle's sub-step holds a PET


def test_pet_of_a_diverge_is_the_follower_it_leaves():
    a = pet_arrays(2, 2)
    a["mainline"][0] = True
    a["mainline"][1, 1] = True  # slot 0 leaves the mainline at row 1
    a["leader_slot"][0, 1] = 0  # slot 1 followed it at 16 m
    a["gap"][0, 1] = 16.0
    pet = measures.post_encroachment_times(**a)
    assert pet[0, 0] == pytest.approx(16.0 / 20.0) and np.isinf(pet[0, 1])


def test_no_pet_without_a_change_of_stream_or_a_partner():
    a = pet_arrays(2, 2)
    a["mainline"][1, 0] = True  # slot 0 merges with no leader and no follower
    assert np.isinf(measures.post_encroachment_times(**a)).all()
    a["valid"][0, 0] = False  # a vehicle that just appeared did not change streams
    a["leader_slot"][1, 1] = 0
    a["gap"][1, 1] = 5.0
    assert np.isinf(measures.post_encroachment_times(**a)).all()


def test_grouped_sums_split_any_quantity_like_events():
    values = torch.tensor([[0.1, 0.2], [0.3, 0.4]], dtype=torch.float64)
    speed = torch.tensor([[10.0, 1.0], [6.0, 0.0]])
    equipped, mainline = torch.tensor([True, False]), torch.tensor([[True, False], [False, False]])
    sums = measures.grouped_sums(values, speed, equipped, mainline)
    assert sums["at_speed"] == pytest.approx(0.4) and sums["creep"] == pytest.approx(0.6)
    assert sums["equipped_mainline"] == pytest.approx(0.1) and sums["equipped_non_mainline"] == pytest.approx(0.3)
    assert sums["human_non_mainline"] == pytest.approx(0.6) and sums["human_mainline"] == 0.0
    events = values > 0.15
    assert measures.event_groups(events, speed, equipped, mainline) == {
        group: int(value) for group, value in measures.grouped_sums(events, speed, equipped, mainline).items()
    }
