"""The safety-measure seam: TTC as the paper's measure, and what another measure changes."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.environment import actions
from saint_torchrl.environment.safety import TIME_TO_COLLISION, SafetyMeasure, safety_measure
from saint_torchrl.method import ttc_readings


def drac() -> SafetyMeasure:
    return SafetyMeasure(
        "deceleration rate to avoid a crash", "drac", "DRAC", "m/s^2",
        warns_below=False, undefined=0.0, grid_low=0.0, grid_step=0.5, grid_size=11, is_time=False,
    )  # fmt: skip


def test_the_action_grid_is_the_measures():
    assert actions.TTC_ACTIONS == TIME_TO_COLLISION.grid_size == 21
    assert actions.MAX_TTC_THRESHOLD == TIME_TO_COLLISION.max_threshold == 10.0
    every = torch.arange(actions.TTC_ACTIONS)
    assert torch.equal(actions.ttc_threshold_of_action(every), TIME_TO_COLLISION.threshold_of_action(every))
    assert torch.equal(actions.action_of_ttc_threshold(actions.ttc_threshold_of_action(every)), every)


def test_ttc_warns_below_and_never_where_undefined():
    values = torch.tensor([0.5, 2.0, 3.0, float("inf")])
    assert TIME_TO_COLLISION.warns(values, torch.tensor(2.0)).tolist() == [True, False, False, False]


def test_a_measure_that_warns_above_its_threshold_flips_the_readings():
    values = torch.tensor([[1.0, 4.0]])  # one sub-step, two vehicles
    near, valid = torch.tensor([[False, True]]), torch.ones(1, 2, dtype=torch.bool)
    counts = ttc_readings.instantaneous(values, near, valid, torch.tensor([2.0]), measure=drac())
    assert (counts.false_positives.item(), counts.false_negatives.item(), counts.true_positives.item()) == (0, 0, 1)
    counts = ttc_readings.instantaneous(values, near, valid, torch.tensor([2.0]))  # TTC: below warns
    assert (counts.false_positives.item(), counts.false_negatives.item(), counts.true_positives.item()) == (1, 1, 0)


def test_the_predictive_horizon_needs_a_time():
    with pytest.raises(ValueError, match="DRAC is in m/s"):
        ttc_readings.horizon_steps("predictive", torch.tensor([2.0]), 10, 1.0, measure=drac())
    assert ttc_readings.horizon_steps("event", torch.tensor([2.0]), 10, 1.0, measure=drac()).item() == 0


def test_bad_measures_are_refused():
    with pytest.raises(ValueError, match="would warn"):
        SafetyMeasure("bad", "x", "X", "s", True, float("-inf"), 0.0, 1.0, 3, True)
    with pytest.raises(ValueError, match="grid_step"):
        SafetyMeasure("bad", "x", "X", "s", True, float("inf"), 0.0, 0.0, 3, True)
    with pytest.raises(ValueError, match="measure must be one of time_to_collision"):
        safety_measure("drac")
