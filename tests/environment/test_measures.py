"""Pure measures on hand-computed cases (no SUMO)."""

from __future__ import annotations

import math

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
