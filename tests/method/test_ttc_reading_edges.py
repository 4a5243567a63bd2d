"""R_TTC's readings at their edges: shapes and dtypes, batches, other measures, grids of thresholds (no SUMO).

Written against the mutants that outlived tests/method/test_ttc_readings.py (`.ci/mutation`).
"""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.environment.safety import DECELERATION_RATE
from saint_torchrl.method.ttc_reward_readings import (
    READINGS,
    STATEFUL_READINGS,
    WarningState,
    best_thresholds,
    horizon_steps,
    instantaneous,
    score,
    score_thresholds,
    segment_decision,
    vehicle_decision,
    warnings,
)

INF = float("inf")


def episode(decisions: int = 4, steps: int = 3, slots: int = 3, seed: int = 0):
    """[D, K, S] TTC, near and valid of a random episode, and [D, S] serials (vehicles come and go)."""
    g = torch.Generator().manual_seed(seed)
    ttc = torch.rand(decisions, steps, slots, generator=g) * 4.0
    ttc[torch.rand(ttc.shape, generator=g) < 0.3] = INF
    near = torch.rand(ttc.shape, generator=g) < 0.3
    valid = torch.rand(ttc.shape, generator=g) < 0.9
    vehicle = torch.arange(slots).repeat(decisions, 1) + torch.arange(decisions).reshape(-1, 1) // 2 * slots
    return ttc, near, valid, vehicle


@pytest.mark.parametrize("reading", READINGS)
def test_a_grid_of_thresholds_scores_as_each_threshold_alone(reading):
    ttc, near, valid, vehicle = episode()
    thresholds = torch.tensor([0.0, 0.5, 1.5, 3.0])
    grid = score_thresholds(reading, ttc, near, valid, vehicle, thresholds, decision_interval=1.0)
    for i, threshold in enumerate(thresholds.tolist()):
        state, totals = None, [0, 0, 0]
        for d in range(ttc.shape[0]):
            counts, state = score(
                reading, ttc[d], near[d], valid[d], vehicle[d], torch.tensor([threshold]), state=state,
                decision_interval=1.0,
            )  # fmt: skip
            totals = [t + int(c) for t, c in zip(totals, counts)]
        assert [int(c[i]) for c in grid] == totals, (reading, threshold)
    assert all(c.shape == (4,) and c.dtype == torch.int64 for c in grid)


def test_a_grid_of_thresholds_on_another_measure():
    ttc, near, valid, vehicle = episode(seed=1)
    drac = ttc.clone()  # DRAC warns above its threshold: the counts are not TTC's
    for reading in ("instantaneous", "event"):
        on_drac = score_thresholds(reading, drac, near, valid, vehicle, torch.tensor([1.0]), measure=DECELERATION_RATE)
        on_ttc = score_thresholds(reading, drac, near, valid, vehicle, torch.tensor([1.0]))
        assert on_drac != on_ttc


def test_the_best_threshold_is_the_smallest_of_those_tied_at_the_top():
    assert best_thresholds([1.0, 3.0, 3.0 - 1e-10, 2.0], [0.0, 0.5, 1.0, 1.5]) == (0.5, [0.5, 1.0])
    assert best_thresholds([-4.0, -5.0], [2.0, 3.0]) == (2.0, [2.0])


def test_counts_are_int64_of_one_per_batch_entry():
    ttc, near, valid, _ = episode(decisions=2)
    for reading in (instantaneous, vehicle_decision, segment_decision):
        unbatched = reading(ttc[0], near[0], valid[0], torch.tensor([2.0]))
        batched = reading(ttc, near, valid, torch.tensor([[2.0], [2.0]]))
        for one, two in zip(unbatched, batched):
            assert one.shape == (1,) and two.shape == (2, 1) and two.dtype == torch.int64
        assert [int(c) for c in unbatched] == [int(c[0]) for c in batched]
    state = WarningState.empty((2,), 3)
    state.deadline[0, 1] = 0
    assert state.open_warnings().tolist() == [[1], [0]]


def test_segment_decision_keeps_batch_entries_apart():
    ttc = torch.tensor([[[9.0]], [[9.0]]])  # two decisions, nothing detected
    near = torch.tensor([[[False]], [[True]]])  # a near collision in the second only
    counts = segment_decision(ttc, near, torch.ones(2, 1, 1, dtype=torch.bool), torch.tensor([[2.0], [2.0]]))
    assert counts.false_negatives.tolist() == [[0], [1]]


def test_a_threshold_is_compared_in_the_measures_dtype():
    # 0.1 is not a float32: a float64 TTC of exactly 0.1 s is not below a TTC* of 0.1 s
    ttc, near, valid = torch.tensor([[0.1]], dtype=torch.float64), torch.tensor([[False]]), torch.tensor([[True]])
    assert int(instantaneous(ttc, near, valid, 0.1).false_positives) == 0
    _, state = score("event", ttc, near, valid, torch.tensor([0]), 0.1)
    assert int(state.open_warnings()) == 0  # no warning opened


def test_the_stateless_readings_use_the_measure_given():
    values, near, valid = torch.tensor([[1.0, 4.0]]), torch.tensor([[False, True]]), torch.ones(1, 2, dtype=torch.bool)
    lone = torch.tensor([[3.0]]), torch.tensor([[False]]), torch.tensor([[True]])  # 3 > 2 warns, 3 < 2 does not
    for reading in ("vehicle_decision", "segment_decision"):
        on_drac, _ = score(reading, *lone, None, torch.tensor([2.0]), measure=DECELERATION_RATE)
        on_ttc, _ = score(reading, *lone, None, torch.tensor([2.0]))
        assert int(on_drac.false_positives) == 1 and int(on_ttc.false_positives) == 0, reading
    counts, _ = score(
        "event", values, near, valid, torch.tensor([0, 1]), torch.tensor([2.0]), measure=DECELERATION_RATE
    )
    assert int(counts.false_negatives) == 0  # vehicle 1's DRAC of 4 warned of its near collision
    with pytest.raises(ValueError, match="DRAC is in m/s"):
        score("predictive", values, near, valid, torch.tensor([0, 1]), torch.tensor([2.0]), decision_interval=1.0,
              measure=DECELERATION_RATE)  # fmt: skip


def test_horizons_are_int64_and_bad_readings_or_intervals_are_named():
    star = torch.tensor([1.26])
    for reading, expected in [("event", 0), ("predictive", 13), ("predictive_interval", 10)]:
        horizon = horizon_steps(reading, star, 10, 1.0)
        assert horizon.dtype == torch.int64 and horizon.tolist() == [expected]
    with pytest.raises(ValueError, match=r"^decision_interval must be > 0 s for the predictive reading, got 0.0$"):
        horizon_steps("predictive", star, 10, 0.0)
    with pytest.raises(ValueError, match=r"^the predictive reading holds a warning for the threshold's duration"):
        horizon_steps("predictive", star, 10, 1.0, measure=DECELERATION_RATE)
    expected = r"^reading must be one of event, predictive, predictive_interval to have a horizon; got 'instantaneous'$"
    with pytest.raises(ValueError, match=expected):
        horizon_steps("instantaneous", star, 10, 1.0)
    assert ", ".join(STATEFUL_READINGS) in expected
    with pytest.raises(ValueError, match=r"^the event reading follows vehicles across decisions: pass their serials"):
        score("event", torch.ones(1, 1), torch.zeros(1, 1, dtype=torch.bool), torch.ones(1, 1, dtype=torch.bool),
              None, torch.tensor([2.0]))  # fmt: skip


def test_warnings_on_an_empty_road_and_from_an_empty_state():
    assert WarningState.empty().capacity == 0
    no_slots = torch.zeros(2, 0)
    counts, state = warnings(
        no_slots, no_slots.bool(), no_slots.bool(), torch.zeros(0, dtype=torch.int64), torch.tensor([2.0]),
        torch.tensor([0]), WarningState.empty(),
    )  # fmt: skip
    assert [int(c) for c in counts] == [0, 0, 0] and state.capacity == 0


def test_a_reset_empties_only_the_entries_it_names():
    state = WarningState.empty((2,), 2)
    state.near[1, 0] = True
    state.deadline[1, 1] = 3
    kept = state.reset(torch.tensor([True, False]))
    assert kept.near.tolist() == [[False, False], [True, False]]
    assert kept.deadline.tolist() == [[-2, -2], [-2, 3]]
    emptied = state.reset(torch.tensor([False, True]))
    assert not emptied.near.any() and emptied.open_warnings().tolist() == [[0], [0]]
