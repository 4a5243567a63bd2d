"""The sweep's torch-free settings agree with what they stand for in the torch-bound modules."""

from __future__ import annotations

from saint_torchrl.environment.actions import MAX_TTC_THRESHOLD, TTC_STEP
from saint_torchrl.reproduction.sweep_plan import TTC_THRESHOLDS


def test_the_motivation_grid_spans_the_ttc_action_grid():
    """TTC_THRESHOLDS is written as 0..10 s (MAX_TTC_THRESHOLD imports torch): every whole second of the grid."""
    assert TTC_THRESHOLDS == tuple(float(t) for t in range(int(MAX_TTC_THRESHOLD) + 1))
    assert all((t / TTC_STEP).is_integer() for t in TTC_THRESHOLDS)  # each one is an action of the grid
