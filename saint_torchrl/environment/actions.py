"""The action contract: what the ACC and TTC actions mean, in both directions.

The env takes a composite action with an ``acc`` and a ``ttc`` group (like TorchRL's
multi-agent envs). Both are categorical indices on a uniform grid (paper, section 4):

==============  =======  ==================================  =================
key             actions  meaning                             grid
==============  =======  ==================================  =================
``acc/action``  25       commanded bumper gap                1, 2, ..., 25 m
``ttc/action``  21       TTC* (time-to-collision threshold)  0, 0.5, ..., 10 s
==============  =======  ==================================  =================

Every other module converts through these functions and constants, so the grids are
written once. The conversions accept Python numbers (and return Python numbers) or
tensors (and return tensors, float32 for gaps and thresholds, int64 for actions).

Examples:
    >>> import torch
    >>> from saint_torchrl.environment.actions import action_of_ttc_threshold, gap_of_action
    >>> gap_of_action(9), action_of_ttc_threshold(4.0)
    (10.0, 8)
    >>> gap_of_action(torch.tensor([0, 24]))
    tensor([ 1., 25.])
"""

from __future__ import annotations

import math
from typing import overload

import torch
from torchrl.data import Categorical, Composite

from saint_torchrl.environment.safety import TIME_TO_COLLISION

__all__ = [
    "GAP_ACTIONS",
    "GAP_STEP",
    "MAX_GAP",
    "MAX_TTC_THRESHOLD",
    "MIN_GAP",
    "TTC_ACTIONS",
    "TTC_STEP",
    "action_of_gap",
    "action_of_ttc_threshold",
    "action_spec",
    "gap_of_action",
    "ttc_threshold_of_action",
]

GAP_ACTIONS = 25  # gap = MIN_GAP + GAP_STEP * action
MIN_GAP = 1.0  # m
GAP_STEP = 1.0  # m
MAX_GAP = MIN_GAP + GAP_STEP * (GAP_ACTIONS - 1)  # 25 m
# The threshold agent's grid is its safety measure's (environment.safety): TTC* = TTC_STEP * action
TTC_ACTIONS = TIME_TO_COLLISION.grid_size  # 21
TTC_STEP = TIME_TO_COLLISION.grid_step  # 0.5 s
MAX_TTC_THRESHOLD = TIME_TO_COLLISION.max_threshold  # 10 s
# in grid steps: float32 observations carry TTC* to about 1e-6 of a step
_TOLERANCE = 1e-4


@overload
def gap_of_action(action: int) -> float: ...
@overload
def gap_of_action(action: torch.Tensor) -> torch.Tensor: ...
def gap_of_action(action):
    """The ACC agent's action -> commanded gap in m."""
    if isinstance(action, torch.Tensor):
        return MIN_GAP + GAP_STEP * action.to(torch.float32)
    return MIN_GAP + GAP_STEP * float(action)


@overload
def ttc_threshold_of_action(action: int) -> float: ...
@overload
def ttc_threshold_of_action(action: torch.Tensor) -> torch.Tensor: ...
def ttc_threshold_of_action(action):
    """The TTC agent's action -> TTC* in s."""
    return TIME_TO_COLLISION.threshold_of_action(action)


def _index(value, low: float, step: float, count: int, name: str, unit: str):
    """The grid index of ``value``; ``ValueError`` when it is off the grid."""
    position = (value - low) / step
    if isinstance(position, torch.Tensor):
        index = torch.round(position)
        on_grid = (position - index).abs() <= _TOLERANCE
        if not bool((on_grid & (index >= 0) & (index < count)).all()):
            raise ValueError(
                f"{name} must be on the grid {low:g}, {low + step:g}, ..., {low + step * (count - 1):g} "
                f"{unit}, got {value}"
            )
        return index.to(torch.int64)
    index = round(position) if math.isfinite(position) else -1
    if not (0 <= index < count and abs(position - index) <= _TOLERANCE):
        raise ValueError(
            f"{name} must be on the grid {low:g}, {low + step:g}, ..., {low + step * (count - 1):g} {unit}, got {value}"
        )
    return int(index)


@overload
def action_of_gap(gap: float, *, name: str = ...) -> int: ...
@overload
def action_of_gap(gap: torch.Tensor, *, name: str = ...) -> torch.Tensor: ...
def action_of_gap(gap, *, name: str = "gap"):
    """Commanded gap in m -> the ACC action; ``ValueError`` off the 1 m grid (naming ``name``)."""
    return _index(gap, MIN_GAP, GAP_STEP, GAP_ACTIONS, name, "m")


@overload
def action_of_ttc_threshold(threshold: float, *, name: str = ...) -> int: ...
@overload
def action_of_ttc_threshold(threshold: torch.Tensor, *, name: str = ...) -> torch.Tensor: ...
def action_of_ttc_threshold(threshold, *, name: str = "TTC*"):
    """TTC* in s -> the TTC action; ``ValueError`` off the 0.5 s grid (naming ``name``)."""
    measure = TIME_TO_COLLISION
    return _index(threshold, measure.grid_low, measure.grid_step, measure.grid_size, name, measure.unit)


def action_spec() -> Composite:
    """The env's (unbatched) action spec: ``("acc", "action")`` and ``("ttc", "action")``."""
    return Composite(
        acc=Composite(action=Categorical(GAP_ACTIONS, shape=(), dtype=torch.int64)),
        ttc=Composite(action=Categorical(TTC_ACTIONS, shape=(), dtype=torch.int64)),
    )
