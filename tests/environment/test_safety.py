"""The safety-measure seam: TTC as the paper's measure, and what another measure changes."""

from __future__ import annotations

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
