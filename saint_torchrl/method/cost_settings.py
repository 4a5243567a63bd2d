"""The settings of the cost channel and of PPO-Lagrangian's multiplier, torch-free.

A constrained MDP keeps safety apart from the reward: a per-decision *cost* and a limit on
its episode sum. :class:`CostSettings` says what one decision's cost is (the transform
:class:`~saint_torchrl.method.cost.SafetyCost` computes it); the Lagrange multiplier's
defaults are OmniSafe's PPOLag (``lagrangian_multiplier_init``, ``lambda_lr``). Nothing here
imports torch, so a recipe's ``--help`` stays light; ``method.training_configs`` nests a
``CostSettings`` in every run's config and ``method.cost`` re-exports it.

Examples:
    >>> CostSettings().measure, CostSettings(kind="graded").kind
    ('time_to_collision', 'graded')
    >>> CostSettings(collision_weight=-1.0).validate()
    Traceback (most recent call last):
    ...
    ValueError: cost.collision_weight must be a number >= 0, got -1.0
"""

from __future__ import annotations

import dataclasses
import math

__all__ = [
    "COST_KINDS",
    "DEFAULT_COLLISION_COST",
    "DEFAULT_COST_LIMIT",
    "LAGRANGIAN_INIT",
    "LAGRANGIAN_LR",
    "CostSettings",
    "finite_number",
]

# "indicator": 1 per valid vehicle-sub-step on the measure's warning side of its threshold
# (Safety-Gymnasium's costs are indicators); "graded": by how far past the threshold, times the
# sub-step length (for TTC, the time integrated TTC, TIT; for DRAC, the DRAC excess in m/s)
COST_KINDS = ("indicator", "graded")
# What one real collision costs, on top of the measure's part: R_TTC's weight on a collision
# (the paper's a3 = 10), so that a crash outweighs the warnings around it.
DEFAULT_COLLISION_COST = 10.0
# OmniSafe's PPOLag defaults for the multiplier: its initial value and Adam's learning rate
LAGRANGIAN_INIT = 0.001
LAGRANGIAN_LR = 0.035
# The limit on the mean episode cost under the default cost (TTC < 1.5 s, vehicle-sub-steps):
# about half of what a fixed policy (gap 10 m, TTC* 4 s) costs in a default on-ramp episode
# (8517 and 8636 on seeds 0 and 1, docs/guide/constrained.md), so that the constraint binds.
# OmniSafe's 25 is on Safety-Gymnasium's scale, not this one.
DEFAULT_COST_LIMIT = 4000.0


def finite_number(value: object) -> bool:
    """Whether ``value`` is a finite int or float (not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclasses.dataclass(frozen=True)
class CostSettings:
    """What one decision's cost is: a safety measure, how it is counted, and what a collision adds.

    ``RunConfig.cost`` holds one (the recipes' ``--cost.*`` flags); every training env writes
    the cost and its episode sum beside the rewards
    (:func:`~saint_torchrl.method.training.make_env`), and PPO-Lagrangian constrains it.

    Examples:
        >>> CostSettings(measure="drac", threshold=3.4).threshold
        3.4
        >>> CostSettings(kind="exceedance").validate()
        Traceback (most recent call last):
        ...
        ValueError: cost.kind must be one of indicator, graded; got 'exceedance'
    """

    measure: str = "time_to_collision"  # a key of environment.safety.SAFETY_MEASURES: time_to_collision, drac, ...
    kind: str = "indicator"  # "indicator": 1 per vehicle-sub-step past the threshold; "graded": by how far (x dt)
    threshold: float | None = None  # the measure's threshold; None: the env's SafetyThresholds (TTC 1.5 s, ...)
    collision_weight: float = DEFAULT_COLLISION_COST  # cost of each real collision (0: none)

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field (as its ``--cost.`` flag) and its allowed values.

        The measure's name is checked where the measures are known
        (:class:`~saint_torchrl.method.cost.SafetyCost`, built before any SUMO starts).
        """
        if self.kind not in COST_KINDS:
            raise ValueError(f"cost.kind must be one of {', '.join(COST_KINDS)}; got {self.kind!r}")
        if not (finite_number(self.collision_weight) and self.collision_weight >= 0):
            raise ValueError(f"cost.collision_weight must be a number >= 0, got {self.collision_weight!r}")
        if self.threshold is not None and not finite_number(self.threshold):
            raise ValueError(f"cost.threshold must be a finite number or None, got {self.threshold!r}")
