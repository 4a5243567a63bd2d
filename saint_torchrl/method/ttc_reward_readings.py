"""Readings of R_TTC's false positives and false negatives, as pure tensor functions.

The paper (Das & Won 2021, section 4.1) defines R_TTC = -a1 FP - a2 FN - a3 AC with "a
false positive is recorded in the event that the TTC model with a given TTC* detects a
dangerous situation (TTC < TTC*) and a near-collision is not registered in simulation"
and a false negative the other way round, but not what one *record* is. Each reading
below is one answer; :class:`~saint_torchrl.method.rewards.TTCReward` takes its name and
``studies/ttc_readings.py`` scores recorded traffic with the same functions.

Inputs are one decision interval of the env's ``traffic`` (batch dims ``...`` first):
``time_to_collision``, ``near_collision`` and ``valid`` of shape ``[..., K, S]`` (K
sub-steps, S slots), ``vehicle`` ``[..., S]`` (episode-unique serials, -1 empty) and
TTC* ``threshold`` ``[..., 1]`` in s. A vehicle is *detected* at a sub-step where it is
valid and TTC < TTC* (undefined TTC, +inf, never is); it is *near* where it is valid and
flagged near-collision. Every function takes ``measure``
(:class:`~saint_torchrl.environment.safety.SafetyMeasure`, TTC by default): "detected" is
its warning side of the threshold, and ``ttc`` may be any measure's values.

Readings (:data:`READINGS`):

* ``instantaneous``: per vehicle-sub-step, same instant: FP = detected and not near,
  FN = near and not detected.
* ``vehicle_decision``: per vehicle per decision: a vehicle is warned if detected at any
  sub-step of the interval and near if near at any; FP = warned and not near, FN = near
  and not warned.
* ``segment_decision``: per decision for the whole segment: warned if any vehicle is
  detected, near if any is near; FP and FN are 0 or 1 per decision.
* ``event``, ``predictive``, ``predictive_interval``: per event with a horizon of
  h sub-steps (0; round(TTC* / dt); K, one decision interval). Every detected sub-step s
  of a vehicle covers that vehicle's sub-steps s..s+h (the TTC model's claim "a collision
  is near"); a *warning* is a maximal run of covered sub-steps of one vehicle, so it
  starts where TTC drops below TTC*. A warning is a true positive if the vehicle is near
  at some sub-step of it, else a false positive. A near-collision *onset* (the vehicle
  near at s and not at s - 1) is a false negative if s is not covered, i.e. no warning
  of that vehicle was in force at s. Scoring time: a false negative counts at the
  decision of its onset; a warning counts at the decision holding its first uncovered
  sub-step, i.e. where its horizon closes (possibly decisions after it started, or
  after the vehicle left). Warnings still open when an episode ends are not scored.
  These readings carry :class:`WarningState` across decisions, keyed by serial.

AC (new collisions of the interval) is the same in every reading.

Examples:
    >>> import torch
    >>> ttc = torch.tensor([[3.0], [1.0], [1.0]])  # one vehicle, three sub-steps
    >>> near = torch.tensor([[False], [False], [True]])
    >>> valid = torch.ones(3, 1, dtype=torch.bool)
    >>> instantaneous(ttc, near, valid, torch.tensor([2.0]))
    Counts(false_positives=tensor([1]), false_negatives=tensor([0]), true_positives=tensor([1]))
    >>> counts, state = score("event", ttc, near, valid, torch.tensor([0]), torch.tensor([2.0]))
    >>> counts.false_negatives, counts.false_positives  # the near collision was warned of
    (tensor([0]), tensor([0]))
    >>> state.open_warnings()  # the warning is still in force: it is scored when it closes
    tensor([1])
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import torch

from saint_torchrl.environment.safety import TIME_TO_COLLISION, SafetyMeasure
from saint_torchrl.method.training_configs import (
    READINGS,
    check_reading,
)  # the readings' names, torch-free for the configs

__all__ = [
    "READINGS",
    "STATEFUL_READINGS",
    "Counts",
    "WarningState",
    "best_thresholds",
    "check_reading",
    "horizon_steps",
    "instantaneous",
    "score",
    "score_thresholds",
    "segment_decision",
    "ttc_reward",
    "vehicle_decision",
    "warnings",
]

STATEFUL_READINGS = ("event", "predictive", "predictive_interval")
_UNCOVERED = -2  # a deadline below -1: not covered at the last sub-step of the previous interval


class Counts(NamedTuple):
    """One decision's records, each ``[..., 1]`` int64."""

    false_positives: torch.Tensor
    false_negatives: torch.Tensor
    true_positives: torch.Tensor


def _flags(ttc, near, valid, threshold, measure: SafetyMeasure) -> tuple[torch.Tensor, torch.Tensor]:
    """(detected, near), both masked by ``valid``: [..., K, S]."""
    star = torch.as_tensor(threshold, dtype=ttc.dtype).reshape(*ttc.shape[:-2], 1, 1)
    return valid & measure.warns(ttc, star), valid & near


def _total(values: torch.Tensor, dims: int) -> torch.Tensor:
    """Sum of the last ``dims`` dims, kept as one: [..., *] -> [..., 1] int64."""
    return values.flatten(-dims).sum(-1, keepdim=True, dtype=torch.int64)


def instantaneous(ttc, near, valid, threshold, *, measure: SafetyMeasure = TIME_TO_COLLISION) -> Counts:
    """Per vehicle-sub-step, same instant (the literal reading).

    Examples:
        >>> import torch
        >>> ttc = torch.tensor([[1.0, 5.0], [float("inf"), 2.0]])
        >>> near = torch.tensor([[False, True], [True, False]])
        >>> instantaneous(ttc, near, torch.ones(2, 2, dtype=torch.bool), torch.tensor([3.0]))
        Counts(false_positives=tensor([2]), false_negatives=tensor([2]), true_positives=tensor([0]))
    """
    detected, near = _flags(ttc, near, valid, threshold, measure)
    return Counts(_total(detected & ~near, 2), _total(near & ~detected, 2), _total(detected & near, 2))


def vehicle_decision(ttc, near, valid, threshold, *, measure: SafetyMeasure = TIME_TO_COLLISION) -> Counts:
    """Per vehicle per decision: any detection versus any near collision of the slot's vehicle.

    Examples:
        >>> import torch
        >>> ttc = torch.tensor([[1.0, 5.0], [float("inf"), 2.0]])
        >>> near = torch.tensor([[False, True], [True, False]])
        >>> vehicle_decision(ttc, near, torch.ones(2, 2, dtype=torch.bool), torch.tensor([3.0]))
        Counts(false_positives=tensor([0]), false_negatives=tensor([0]), true_positives=tensor([2]))
    """
    detected, near = _flags(ttc, near, valid, threshold, measure)
    warned, hit = detected.any(-2), near.any(-2)
    return Counts(_total(warned & ~hit, 1), _total(hit & ~warned, 1), _total(warned & hit, 1))


def segment_decision(ttc, near, valid, threshold, *, measure: SafetyMeasure = TIME_TO_COLLISION) -> Counts:
    """Per decision for the whole segment: any detection versus any near collision (0 or 1 each).

    Examples:
        >>> import torch
        >>> ttc, near = torch.tensor([[1.0, 5.0]]), torch.tensor([[False, False]])
        >>> segment_decision(ttc, near, torch.ones(1, 2, dtype=torch.bool), torch.tensor([3.0]))
        Counts(false_positives=tensor([1]), false_negatives=tensor([0]), true_positives=tensor([0]))
    """
    detected, near = _flags(ttc, near, valid, threshold, measure)
    warned, hit = detected.flatten(-2).any(-1, keepdim=True), near.flatten(-2).any(-1, keepdim=True)
    as_int = torch.int64
    return Counts((warned & ~hit).to(as_int), (hit & ~warned).to(as_int), (warned & hit).to(as_int))


@dataclasses.dataclass(frozen=True)
class WarningState:
    """Per vehicle serial, what a warning reading carries from one decision to the next.

    Column ``i`` of every tensor belongs to serial ``i``; batch dims come first.

    Attributes:
        deadline: [..., C] int64, the last sub-step a warning covers, counted from the
            next interval's first sub-step (-1: the last sub-step of this one; below
            -1: no warning in force).
        matched: [..., C] bool, the open warning has seen a near collision.
        near: [..., C] bool, the vehicle was near at the interval's last sub-step (onsets).

    Examples:
        >>> WarningState.empty((2,)).deadline.shape
        torch.Size([2, 0])
    """

    deadline: torch.Tensor
    matched: torch.Tensor
    near: torch.Tensor

    @classmethod
    def empty(cls, batch_shape: tuple[int, ...] | torch.Size = (), capacity: int = 0) -> WarningState:
        """No vehicle seen yet (an env reset)."""
        shape = (*batch_shape, capacity)
        return cls(
            torch.full(shape, _UNCOVERED, dtype=torch.int64),
            torch.zeros(shape, dtype=torch.bool),
            torch.zeros(shape, dtype=torch.bool),
        )

    @property
    def capacity(self) -> int:
        return self.deadline.shape[-1]

    def grown(self, capacity: int) -> WarningState:
        """The same state with room for serials below ``capacity`` (doubling, so growth is rare)."""
        if capacity <= self.capacity:
            return self
        new = WarningState.empty(self.deadline.shape[:-1], max(capacity, 2 * self.capacity))
        n = self.capacity
        new.deadline[..., :n], new.matched[..., :n], new.near[..., :n] = self.deadline, self.matched, self.near
        return new

    def reset(self, mask: torch.Tensor) -> WarningState:
        """The state with the batch entries where ``mask`` (batch-shaped bool) holds emptied."""
        keep = ~mask.reshape(*self.deadline.shape[:-1], 1)
        return WarningState(
            torch.where(keep, self.deadline, torch.full_like(self.deadline, _UNCOVERED)),
            self.matched & keep,
            self.near & keep,
        )

    def open_warnings(self) -> torch.Tensor:
        """[..., 1] int64: warnings in force at the interval's end, not scored yet."""
        return (self.deadline >= -1).sum(-1, keepdim=True)


def horizon_steps(
    reading: str,
    threshold: torch.Tensor,
    steps: int,
    decision_interval: float | None,
    *,
    measure: SafetyMeasure = TIME_TO_COLLISION,
) -> torch.Tensor:
    """The horizon h of a warning reading in sub-steps, shaped like ``threshold`` (int64).

    ``event``: 0; ``predictive``: round(TTC* / dt), dt = ``decision_interval / steps``
    (needs ``decision_interval``, and a ``measure`` whose threshold is a time);
    ``predictive_interval``: ``steps`` (one interval).

    Examples:
        >>> import torch
        >>> horizon_steps("predictive", torch.tensor([0.0, 2.5]), 10, 1.0)
        tensor([ 0, 25])
    """
    threshold = torch.as_tensor(threshold)
    if reading == "event":
        return torch.zeros(threshold.shape, dtype=torch.int64)
    if reading == "predictive_interval":
        return torch.full(threshold.shape, steps, dtype=torch.int64)
    if reading == "predictive":
        measure.check_time("the predictive reading")
        if decision_interval is None or not decision_interval > 0:
            raise ValueError(f"decision_interval must be > 0 s for the predictive reading, got {decision_interval}")
        return torch.round(threshold.to(torch.float64) * steps / decision_interval).to(torch.int64)
    raise ValueError(f"reading must be one of {', '.join(STATEFUL_READINGS)} to have a horizon; got {reading!r}")


def _per_vehicle(flags: torch.Tensor, index: torch.Tensor, capacity: int) -> torch.Tensor:
    """[..., K, S] slot flags -> [..., K, C] serial flags (empty slots dropped)."""
    out = torch.zeros((*flags.shape[:-1], capacity + 1), dtype=flags.dtype)
    out.scatter_(-1, index.unsqueeze(-2).expand_as(flags), flags)
    return out[..., :capacity]


def warnings(
    ttc,
    near,
    valid,
    vehicle,
    threshold,
    horizon: torch.Tensor,
    state: WarningState,
    *,
    measure: SafetyMeasure = TIME_TO_COLLISION,
):
    """Per-event counts of one decision with a horizon of ``horizon`` sub-steps.

    Args:
        ttc: [..., K, S] the safety measure.
        near: [..., K, S] near-collision flags.
        valid: [..., K, S] occupied slots.
        vehicle: [..., S] serials (-1 empty); a serial keeps its column across decisions.
        threshold: [..., 1] TTC* in s.
        horizon: [..., 1] int64, h >= 0 sub-steps (:func:`horizon_steps`).
        state: the previous decision's :class:`WarningState` (``WarningState.empty()`` first).
        measure: what ``ttc`` holds and which side of ``threshold`` warns (TTC: below).

    Returns:
        (:class:`Counts`, the new state). Pure: ``state`` is not modified.

    Examples:
        >>> import torch
        >>> ttc = torch.tensor([[1.0], [9.0]])  # detected at sub-step 0 only (TTC* 2 s)
        >>> near, valid = torch.zeros(2, 1, dtype=torch.bool), torch.ones(2, 1, dtype=torch.bool)
        >>> star, horizon = torch.tensor([2.0]), torch.tensor([0])
        >>> counts, state = warnings(ttc, near, valid, torch.tensor([0]), star, horizon, WarningState.empty())
        >>> counts.false_positives  # its run ended at sub-step 1 without a near collision
        tensor([1])
    """
    detected, near = _flags(ttc, near, valid, threshold, measure)
    batch, steps = ttc.shape[:-2], ttc.shape[-2]
    vehicle = vehicle.expand(*batch, vehicle.shape[-1])
    state = state.grown(int(vehicle.max()) + 1 if vehicle.numel() else 0)
    capacity = state.capacity
    index = torch.where(vehicle >= 0, vehicle, torch.full_like(vehicle, capacity))
    detected, near = _per_vehicle(detected, index, capacity), _per_vehicle(near, index, capacity)
    horizon = torch.as_tensor(horizon, dtype=torch.int64).reshape(*batch, 1).numpy()
    # The sub-step recurrence runs in numpy: a dozen elementwise ops per sub-step cost a
    # few microseconds each in torch and well under one in numpy (measured: 0.9 ms a
    # decision in torch, most of R_TTC's cost).
    detected, near = detected.numpy(), near.numpy()
    deadline, matched, previous_near = state.deadline.numpy(), state.matched.numpy(), state.near.numpy()
    previous_covered = deadline >= -1
    fp = np.zeros(deadline.shape, dtype=np.int64)
    fn, tp = np.zeros_like(fp), np.zeros_like(fp)
    for k in range(steps):
        hit = near[..., k, :]
        deadline = np.where(detected[..., k, :], np.maximum(deadline, horizon + k), deadline)
        covered = deadline >= k
        closed = previous_covered & ~covered  # the horizon closed at sub-step k - 1
        fp += closed & ~matched
        tp += closed & matched
        fn += hit & ~previous_near & ~covered
        matched = (matched | hit) & covered
        previous_near, previous_covered = hit, covered
    deadline = np.maximum(deadline - steps, _UNCOVERED)
    new = WarningState(torch.from_numpy(deadline), torch.from_numpy(matched), torch.from_numpy(previous_near.copy()))
    counts = (torch.from_numpy(total.sum(-1, keepdims=True)) for total in (fp, fn, tp))
    return Counts(*counts), new


def score(
    reading: str,
    ttc: torch.Tensor,
    near: torch.Tensor,
    valid: torch.Tensor,
    vehicle: torch.Tensor | None,
    threshold: torch.Tensor,
    *,
    state: WarningState | None = None,
    decision_interval: float | None = None,
    measure: SafetyMeasure = TIME_TO_COLLISION,
) -> tuple[Counts, WarningState | None]:
    """One decision's :class:`Counts` under ``reading``, and the state for the next decision.

    The stateless readings ignore ``vehicle`` and ``state`` and return ``None`` for the
    state; the warning readings need ``vehicle`` and start from ``WarningState.empty()``
    when ``state`` is ``None``.

    Examples:
        >>> import torch
        >>> ttc, near = torch.tensor([[1.0]]), torch.tensor([[True]])
        >>> valid, serial = torch.tensor([[True]]), torch.tensor([0])
        >>> score("vehicle_decision", ttc, near, valid, serial, torch.tensor([0.0]))[0].false_negatives
        tensor([1])
    """
    check_reading(reading)
    if reading == "instantaneous":
        return instantaneous(ttc, near, valid, threshold, measure=measure), None
    if reading == "vehicle_decision":
        return vehicle_decision(ttc, near, valid, threshold, measure=measure), None
    if reading == "segment_decision":
        return segment_decision(ttc, near, valid, threshold, measure=measure), None
    if vehicle is None:
        raise ValueError(f"the {reading} reading follows vehicles across decisions: pass their serials (vehicle)")
    threshold = torch.as_tensor(threshold, dtype=ttc.dtype).reshape(*ttc.shape[:-2], 1)
    horizon = horizon_steps(reading, threshold, ttc.shape[-2], decision_interval, measure=measure)
    if state is None:
        state = WarningState.empty(ttc.shape[:-2])
    return warnings(ttc, near, valid, vehicle, threshold, horizon, state, measure=measure)


def score_thresholds(
    reading: str,
    ttc: torch.Tensor,
    near: torch.Tensor,
    valid: torch.Tensor,
    vehicle: torch.Tensor,
    thresholds: torch.Tensor,
    *,
    decision_interval: float | None = None,
    measure: SafetyMeasure = TIME_TO_COLLISION,
) -> Counts:
    """One recorded episode scored at every threshold of a grid: episode totals of FP, FN and TP.

    With a policy that ignores TTC* the traffic does not depend on it, so one recording
    serves the whole grid (``studies/ttc_readings.py``, ``studies/step_length.py``).

    Args:
        ttc: [D, K, S] the safety measure over the episode's D decisions.
        near: [D, K, S] near-collision flags.
        valid: [D, K, S] occupied slots.
        vehicle: [D, S] serials.
        thresholds: [n] the thresholds to score.

    Returns:
        :class:`Counts` of ``[n]`` int64 totals.

    Examples:
        >>> import torch
        >>> ttc = torch.tensor([[[1.0], [1.0]]])  # one decision, two sub-steps, one vehicle
        >>> near, valid = torch.tensor([[[False], [True]]]), torch.ones(1, 2, 1, dtype=torch.bool)
        >>> score_thresholds("event", ttc, near, valid, torch.tensor([[0]]), torch.tensor([0.0, 2.0])).false_negatives
        tensor([1, 0])
    """
    n, decisions = len(thresholds), ttc.shape[0]
    if reading not in STATEFUL_READINGS:  # all decisions at once: batch [thresholds, decisions]
        star = thresholds.view(n, 1, 1).expand(n, decisions, 1)
        counts, _ = score(reading, *(x.expand(n, *x.shape) for x in (ttc, near, valid)), None, star, measure=measure)
        return Counts(*(c.sum((1, 2)) for c in counts))
    totals = torch.zeros(3, n, dtype=torch.int64)
    state, star = None, thresholds.view(n, 1)
    for d in range(decisions):
        ttc_d, near_d, valid_d = (x[d].expand(n, *x[d].shape) for x in (ttc, near, valid))
        counts, state = score(
            reading,
            ttc_d,
            near_d,
            valid_d,
            vehicle[d],
            star,
            state=state,
            decision_interval=decision_interval,
            measure=measure,
        )
        totals += torch.stack([c.flatten() for c in counts])
    return Counts(*totals.unbind(0))


def ttc_reward(counts: Counts, collisions, alpha: tuple[float, float, float]):
    """R_TTC = -a1 FP - a2 FN - a3 AC (section 4.1) from the counts of one decision or one episode.

    The formula's one home: :class:`~saint_torchrl.method.rewards.TTCReward` and the studies that
    score a recorded episode at every TTC* (``saint_torchrl.reproduction.studies``) call it.
    Tensors, arrays and numbers alike; ``collisions`` broadcasts against the counts.

    Examples:
        >>> import torch
        >>> ttc_reward(Counts(torch.tensor([2]), torch.tensor([1]), torch.tensor([5])), 1, (1.0, 2.0, 10.0))
        tensor([-14.])
    """
    a1, a2, a3 = alpha
    return -(a1 * counts.false_positives + a2 * counts.false_negatives + a3 * collisions)


def best_thresholds(rewards, thresholds) -> tuple[float, list[float]]:
    """(the best threshold, every threshold tied with it) of rewards over a grid (the smallest first)."""
    rewards = np.asarray(rewards, dtype=float)
    top = rewards.max()
    tied = [float(t) for t, r in zip(thresholds, rewards) if r >= top - 1e-9]
    return tied[0], tied
