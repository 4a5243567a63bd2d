"""The safety-measure seam: TTC as the paper's measure, and what another measure changes."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from saint_torchrl.environment import actions
from saint_torchrl.environment.safety import (
    SAFETY_MEASURES,
    TIME_TO_COLLISION,
    SafetyMeasure,
    SafetyThresholds,
    safety_measure,
)
from saint_torchrl.method import ttc_reward_readings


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
    counts = ttc_reward_readings.instantaneous(values, near, valid, torch.tensor([2.0]), measure=drac())
    assert (counts.false_positives.item(), counts.false_negatives.item(), counts.true_positives.item()) == (0, 0, 1)
    counts = ttc_reward_readings.instantaneous(values, near, valid, torch.tensor([2.0]))  # TTC: below warns
    assert (counts.false_positives.item(), counts.false_negatives.item(), counts.true_positives.item()) == (1, 1, 0)


def test_the_predictive_horizon_needs_a_time():
    with pytest.raises(ValueError, match="DRAC is in m/s"):
        ttc_reward_readings.horizon_steps("predictive", torch.tensor([2.0]), 10, 1.0, measure=drac())
    assert ttc_reward_readings.horizon_steps("event", torch.tensor([2.0]), 10, 1.0, measure=drac()).item() == 0


def test_bad_measures_are_refused():
    with pytest.raises(ValueError, match="would warn"):
        SafetyMeasure("bad", "x", "X", "s", True, float("-inf"), 0.0, 1.0, 3, True)
    with pytest.raises(ValueError, match="grid_step"):
        SafetyMeasure("bad", "x", "X", "s", True, float("inf"), 0.0, 0.0, 3, True)
    with pytest.raises(ValueError, match="measure must be one of time_to_collision, drac, mdrac.*got 'dracula'"):
        safety_measure("dracula")


def test_every_registered_measure_is_a_traffic_key_that_never_warns_where_undefined():
    from saint_torchrl.environment.traffic import TRAFFIC_SCHEMA

    assert set(SAFETY_MEASURES) == {
        "time_to_collision",
        "drac",
        "mdrac",
        "time_headway",
        "post_encroachment_time",
        "accel",
    }
    for key, measure in SAFETY_MEASURES.items():
        kind, _, fill = TRAFFIC_SCHEMA[key]
        assert kind == "step", key  # per vehicle and sub-step
        for threshold in (measure.grid_low, measure.max_threshold):
            assert not measure.warns(np.float32(fill), np.float32(threshold)), key  # an empty slot never warns
    assert safety_measure("drac").warns(np.float32(3.5), np.float32(3.0))
    assert safety_measure("accel").warns(np.float32(-3.5), np.float32(-3.0))  # hard braking
    assert not safety_measure("post_encroachment_time").warns(np.float32(np.inf), np.float32(2.0))


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("ttc_exposure", 0.0, r"safety_thresholds.ttc_exposure must be a number of s in \(0, 60\], got 0.0"),
        ("drac", -3.0, r"safety_thresholds.drac must be a number of m/s\^2 in \(0, 100\], got -3.0"),
        ("pet", float("nan"), "safety_thresholds.pet"),
        ("reaction_time", -0.5, r"safety_thresholds.reaction_time must be a number of s in \[0, 10\]"),
        ("hard_braking", "3", "safety_thresholds.hard_braking"),
        ("mdrac", True, "safety_thresholds.mdrac"),
    ],
)
def test_bad_thresholds_name_the_field_and_its_range(field, value, message):
    with pytest.raises(ValueError, match=message):
        SafetyThresholds(**{field: value})
    assert SafetyThresholds(reaction_time=0.0).reaction_time == 0.0  # no reaction time is a valid reading


def test_a_grid_of_one_threshold_is_a_grid_and_of_none_is_refused():
    one = SafetyMeasure("one", "x", "X", "s", True, float("inf"), 2.0, 1.0, 1, True)
    assert one.max_threshold == 2.0
    with pytest.raises(ValueError, match="grid_size >= 1, got 1.0 and 0"):
        SafetyMeasure("none", "x", "X", "s", True, float("inf"), 2.0, 1.0, 0, True)


def test_the_undefined_value_is_checked_against_the_largest_threshold():
    # thresholds 0, 1, 2, 3, 4: an undefined 5 never warns below them, an undefined 3.5 warns below 4
    assert SafetyMeasure("ok", "x", "X", "s", True, 5.0, 0.0, 1.0, 5, True).max_threshold == 4.0
    with pytest.raises(ValueError, match="undefined=3.5 of X would warn"):
        SafetyMeasure("bad", "x", "X", "s", True, 3.5, 0.0, 1.0, 5, True)


def test_thresholds_of_actions_start_at_the_grids_low_end():
    from saint_torchrl.environment.safety import HARD_BRAKING

    assert HARD_BRAKING.threshold_of_action(2) == -9.0 and HARD_BRAKING.max_threshold == 0.0
    thresholds = TIME_TO_COLLISION.threshold_of_action(torch.tensor([0, 3], dtype=torch.float64))
    assert thresholds.dtype == torch.float32 and thresholds.tolist() == [0.0, 1.5]


@pytest.mark.parametrize(
    "field, unit, high",
    [("ttc_exposure", "s", 60), ("drac", "m/s^2", 100), ("mdrac", "m/s^2", 100), ("pet", "s", 60),
     ("hard_braking", "m/s^2", 100)],
)  # fmt: skip
def test_every_threshold_range_is_open_at_zero_and_closed_at_its_top(field, unit, high):
    assert getattr(SafetyThresholds(**{field: high}), field) == high
    assert getattr(SafetyThresholds(**{field: 0.5}), field) == 0.5
    message = rf"^safety_thresholds.{field} must be a number of {re.escape(unit)} in \(0, {high}\]"
    for value in (0.0, high + 0.5):
        with pytest.raises(ValueError, match=message):
            SafetyThresholds(**{field: value})


def test_the_reaction_time_range_is_closed_at_both_ends():
    assert SafetyThresholds(reaction_time=10.0).reaction_time == 10.0
    with pytest.raises(ValueError, match=r"reaction_time must be a number of s in \[0, 10\], got 10.5"):
        SafetyThresholds(reaction_time=10.5)
