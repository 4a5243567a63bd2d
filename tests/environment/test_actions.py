"""The action contract both ways, on numbers and tensors (no SUMO)."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.environment import actions
from saint_torchrl.environment.actions import (
    action_of_gap,
    action_of_ttc_threshold,
    action_spec,
    gap_of_action,
    ttc_threshold_of_action,
)


def test_the_paper_grids():
    gaps = [gap_of_action(a) for a in range(actions.GAP_ACTIONS)]
    thresholds = [ttc_threshold_of_action(a) for a in range(actions.TTC_ACTIONS)]
    assert gaps == [float(g) for g in range(1, 26)]  # 1, 2, ..., 25 m (section 4)
    assert thresholds == [0.5 * a for a in range(21)]  # 0, 0.5, ..., 10 s
    assert (actions.MAX_GAP, actions.MAX_TTC_THRESHOLD) == (25.0, 10.0)
    assert action_of_ttc_threshold(4.0) == 8  # Zhu's TTC*


@pytest.mark.parametrize(
    "count, forward, backward",
    [
        (actions.GAP_ACTIONS, gap_of_action, action_of_gap),
        (actions.TTC_ACTIONS, ttc_threshold_of_action, action_of_ttc_threshold),
    ],
)
def test_round_trips_on_numbers_and_tensors(count, forward, backward):
    for action in range(count):
        value = forward(action)
        assert isinstance(value, float) and backward(value) == action
    every = torch.arange(count)
    values = forward(every)
    assert values.dtype == torch.float32 and torch.equal(backward(values), every)
    assert backward(values).dtype == torch.int64
    # float32 observations carry TTC* inexactly (x / 10 * 10): still on the grid
    assert torch.equal(backward(values / 10 * 10), every)


@pytest.mark.parametrize("bad", [0.5, 26.0, -1.0, 3.3, float("nan"), float("inf")])
def test_off_grid_gaps_are_refused(bad):
    with pytest.raises(ValueError, match="gap must be on the grid 1, 2, ..., 25 m"):
        action_of_gap(bad)


def test_off_grid_thresholds_name_the_parameter():
    with pytest.raises(ValueError, match="TTC"):
        action_of_ttc_threshold(torch.tensor([4.0, 4.2]))
    with pytest.raises(ValueError, match="ttc_threshold must be on the grid 0, 0.5, ..., 10 s, got 10.5"):
        action_of_ttc_threshold(10.5, name="ttc_threshold")


def test_the_spec_holds_every_action_and_nothing_else():
    spec = action_spec()
    for key, n, meaning, largest in (
        (("acc", "action"), actions.GAP_ACTIONS, gap_of_action, 25.0),
        (("ttc", "action"), actions.TTC_ACTIONS, ttc_threshold_of_action, 10.0),
    ):
        leaf = spec[key]
        assert leaf.shape == () and leaf.dtype == torch.int64
        assert all(leaf.is_in(torch.tensor(a)) for a in range(n))  # every index of the grid is an action
        assert not leaf.is_in(torch.tensor(n)) and not leaf.is_in(torch.tensor(-1))
        assert meaning(n - 1) == largest  # the spec's last action is the grid's end, no more, no less
