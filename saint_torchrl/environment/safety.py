"""The surrogate safety measure the threshold agent thresholds: what it is called, which way warns, its grid.

SAINT-ACC's threshold agent (the ``ttc`` group of the action: its role) picks a threshold
on one *measure* of how close a vehicle is to a collision: time to collision in the paper.
Other measures in the traffic-safety literature warn the other way round (deceleration
rate to avoid a crash, DRAC, warns *above* its threshold) or are not times (so a warning
cannot last "as long as the threshold"). A :class:`SafetyMeasure` says all of that in one
object, so R_TTC's readings (:mod:`saint_torchrl.method.ttc_reward_readings`), the reward
(:class:`~saint_torchrl.method.rewards.TTCReward`) and the action grid
(:mod:`saint_torchrl.environment.actions`) ask it instead of assuming TTC.

Examples:
    >>> import torch
    >>> TIME_TO_COLLISION.warns(torch.tensor([1.0, 3.0, float("inf")]), torch.tensor(2.0))
    tensor([ True, False, False])
    >>> TIME_TO_COLLISION.threshold_of_action(8), TIME_TO_COLLISION.max_threshold
    (4.0, 10.0)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

__all__ = [
    "DECELERATION_RATE",
    "HARD_BRAKING",
    "MODIFIED_DECELERATION_RATE",
    "POST_ENCROACHMENT_TIME",
    "SAFETY_MEASURES",
    "TIME_HEADWAY",
    "TIME_TO_COLLISION",
    "SafetyMeasure",
    "SafetyThresholds",
    "safety_measure",
]


@dataclasses.dataclass(frozen=True)
class SafetyMeasure:
    """A per-vehicle, per-sub-step safety measure and the threshold grid its agent chooses from.

    Args:
        name: what a reader calls it ("time to collision").
        key: the ``traffic`` entry holding it, ``[..., K, S]``.
        symbol: its short name in messages ("TTC"; the threshold is then "TTC*").
        unit: of the measure and the threshold.
        warns_below: ``True`` when a value below the threshold warns (TTC); ``False`` when a
            value above it does (DRAC).
        undefined: the value the traffic holds where the measure is undefined (TTC: +inf,
            no closing leader); it never warns.
        grid_low: the agent's lowest threshold; its thresholds are ``grid_low + grid_step * a``
            for actions ``a = 0 .. grid_size - 1``.
        grid_step: the step between two thresholds.
        grid_size: how many thresholds (actions) there are.
        is_time: the threshold is a time in s, so a warning may be held for it (the
            ``predictive`` reading's horizon).

    Examples:
        >>> drac = SafetyMeasure(
        ...     "deceleration rate to avoid a crash", "drac", "DRAC", "m/s^2",
        ...     warns_below=False, undefined=0.0, grid_low=0.0, grid_step=0.5, grid_size=11, is_time=False,
        ... )
        >>> import torch
        >>> drac.warns(torch.tensor([0.0, 4.0]), torch.tensor(3.0))
        tensor([False,  True])
    """

    name: str
    key: str
    symbol: str
    unit: str
    warns_below: bool
    undefined: float
    grid_low: float
    grid_step: float
    grid_size: int
    is_time: bool

    def __post_init__(self):
        if not self.grid_step > 0 or self.grid_size < 1:
            raise ValueError(f"grid_step must be > 0 and grid_size >= 1, got {self.grid_step} and {self.grid_size}")
        if self.warns(np.float64(self.undefined), np.float64(self.grid_low + self.grid_step * (self.grid_size - 1))):
            raise ValueError(f"undefined={self.undefined} of {self.symbol} would warn: it must never warn")

    @property
    def max_threshold(self) -> float:
        """The largest threshold of the grid."""
        return self.grid_low + self.grid_step * (self.grid_size - 1)

    def warns(self, values, threshold):
        """Where ``values`` are on the warning side of ``threshold`` (tensors or numpy, broadcast)."""
        return values < threshold if self.warns_below else values > threshold

    def threshold_of_action(self, action):
        """The agent's action -> threshold (a Python number, or a float32 tensor)."""
        if isinstance(action, torch.Tensor):
            return self.grid_low + self.grid_step * action.to(torch.float32)
        return self.grid_low + self.grid_step * float(action)

    def check_time(self, what: str) -> None:
        """``ValueError`` unless the threshold is a time (``what`` needs one)."""
        if not self.is_time:
            raise ValueError(f"{what} holds a warning for the threshold's duration: {self.symbol} is in {self.unit}")


# The paper's measure (section 3): TTC_F = (x_L - x_F - l_L) / (v_F - v_L) when closing,
# +inf otherwise (environment.measures.time_to_collision); TTC* in 0, 0.5, ..., 10 s.
TIME_TO_COLLISION = SafetyMeasure(
    name="time to collision",
    key="time_to_collision",
    symbol="TTC",
    unit="s",
    warns_below=True,
    undefined=float("inf"),
    grid_low=0.0,
    grid_step=0.5,
    grid_size=21,
    is_time=True,
)
# The surrogate safety measures beside it (docs/guide/safety.md), each a ``traffic`` entry per
# vehicle and sub-step. DRAC and MDRAC are SUMO's SSM device's (0.5 dv^2 / gap, 0.5 dv / (TTC - 1 s)).
DECELERATION_RATE = SafetyMeasure(
    name="deceleration rate to avoid a crash",
    key="drac",
    symbol="DRAC",
    unit="m/s^2",
    warns_below=False,
    undefined=0.0,
    grid_low=0.0,
    grid_step=0.5,
    grid_size=21,
    is_time=False,
)
MODIFIED_DECELERATION_RATE = dataclasses.replace(
    DECELERATION_RATE, name="modified deceleration rate to avoid a crash", key="mdrac", symbol="MDRAC"
)
TIME_HEADWAY = SafetyMeasure(
    name="time headway",
    key="time_headway",
    symbol="TH",
    unit="s",
    warns_below=True,
    undefined=float("inf"),
    grid_low=0.0,
    grid_step=0.25,
    grid_size=21,
    is_time=True,
)
# at the sub-step and slot of a merge or diverge only (measures.post_encroachment_times), +inf elsewhere
POST_ENCROACHMENT_TIME = dataclasses.replace(
    TIME_HEADWAY, name="post-encroachment time", key="post_encroachment_time", symbol="PET", grid_step=0.5
)
# the acceleration itself, warning below a negative threshold: hard braking
HARD_BRAKING = SafetyMeasure(
    name="hard braking (acceleration)",
    key="accel",
    symbol="a",
    unit="m/s^2",
    warns_below=True,
    undefined=0.0,
    grid_low=-10.0,
    grid_step=0.5,
    grid_size=21,
    is_time=False,
)
SAFETY_MEASURES = {
    measure.key: measure
    for measure in (
        TIME_TO_COLLISION,
        DECELERATION_RATE,
        MODIFIED_DECELERATION_RATE,
        TIME_HEADWAY,
        POST_ENCROACHMENT_TIME,
        HARD_BRAKING,
    )
}


@dataclasses.dataclass(frozen=True)
class SafetyThresholds:
    """The thresholds the env's surrogate safety measures are counted against (docs/guide/safety.md).

    Defaults are SUMO's SSM device's where it has the measure (``--device.ssm.thresholds``),
    except TET's TTC, for which the issue of time exposed TTC takes Van der Horst's 1.5 s;
    the literature's values are beside each field.

    Args:
        ttc_exposure: s, the TTC at or below which time counts in TET and TIT (Van der Horst's
            1.5 s; SSM's TTC conflict threshold is 3 s; Minderhoud & Bovy leave it to the user).
        drac: m/s^2, DRAC above which a vehicle-sub-step is an exceedance (SSM: 3.0; AASHTO's
            3.4 is the common literature value).
        mdrac: m/s^2, the same for MDRAC (SSM: 3.4).
        reaction_time: s, MDRAC's perception-reaction time (SSM's ``mdrac.prt``: 1 s).
        pet: s, PET below which a merge or diverge is a conflict (SSM and the literature: 2 s).
        hard_braking: m/s^2, a deceleration beyond which braking is hard (3 m/s^2, about 0.3 g:
            beyond the ACC's comfortable 2.6 m/s^2 bound and the human drivers' usual braking).

    Examples:
        >>> SafetyThresholds().drac, SafetyThresholds(ttc_exposure=3.0).ttc_exposure
        (3.0, 3.0)
        >>> SafetyThresholds(pet=-1.0)
        Traceback (most recent call last):
        ...
        ValueError: safety_thresholds.pet must be a number of s in (0, 60], got -1.0
    """

    ttc_exposure: float = 1.5
    drac: float = 3.0
    mdrac: float = 3.4
    reaction_time: float = 1.0
    pet: float = 2.0
    hard_braking: float = 3.0

    def __post_init__(self):
        # field -> (unit, low, high, whether low itself is allowed): a reaction time of 0 is a reading
        ranges = dict(
            ttc_exposure=("s", 0.0, 60.0, False),
            drac=("m/s^2", 0.0, 100.0, False),
            mdrac=("m/s^2", 0.0, 100.0, False),
            reaction_time=("s", 0.0, 10.0, True),
            pet=("s", 0.0, 60.0, False),
            hard_braking=("m/s^2", 0.0, 100.0, False),
        )
        for field, (unit, low, high, closed) in ranges.items():
            value = getattr(self, field)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and (low <= value if closed else low < value) and value <= high):
                raise ValueError(
                    f"safety_thresholds.{field} must be a number of {unit} in {'[' if closed else '('}{low:g}, "
                    f"{high:g}], got {value!r}"
                )


def safety_measure(measure: str | SafetyMeasure, *, name: str = "measure") -> SafetyMeasure:
    """The :class:`SafetyMeasure` of a name in :data:`SAFETY_MEASURES` (or the measure itself).

    Raises:
        ValueError: an unknown name, naming ``name`` and the known ones.
    """
    if isinstance(measure, SafetyMeasure):
        return measure
    if measure not in SAFETY_MEASURES:
        raise ValueError(f"{name} must be one of {', '.join(SAFETY_MEASURES)} or a SafetyMeasure; got {measure!r}")
    return SAFETY_MEASURES[measure]
