"""Traffic measures as pure array functions (Das & Won 2021, section 3).

Every function works elementwise on arrays of any matching shape (typically
``[sub-steps, slots]``), torch tensors or numpy arrays alike (the result has the
input's kind), and needs no simulator, so each is unit-tested on hand-computed
cases. The env measures with numpy (a fraction of torch's per-call cost on arrays of
a few hundred elements); reward transforms and tests call the same functions on
tensors.
"""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
import torch

Array = TypeVar("Array", torch.Tensor, np.ndarray)

__all__ = [
    "AT_SPEED",
    "Array",
    "DELAY_SPEED_FLOOR",
    "EVENT_GROUPS",
    "NEAR_COLLISION_GAP",
    "density",
    "event_groups",
    "jerk",
    "masked_mean",
    "mean_delay",
    "near_collision",
    "onsets",
    "time_headway",
    "time_to_collision",
    "travel_time",
]

NEAR_COLLISION_GAP = 2.5  # m, SUMO's default minGap, the paper's near-collision gap
# m/s: a near-collision event whose follower moves at least this fast is "at speed"; slower
# ones are queue creep (stop-and-go at walking pace, e.g. 77 % of SAINT-ACC's at 20 %)
AT_SPEED = 5.0
# the groups event_groups splits near-collision events into: by speed, and by who and where
EVENT_GROUPS = (
    "at_speed",
    "creep",
    "equipped_mainline",
    "equipped_non_mainline",
    "human_mainline",
    "human_non_mainline",
)


def _namespace(array) -> Any:
    """numpy for numpy arrays, torch for tensors: the functions below need only
    ``where``, ``isfinite`` and ``full_like``, which both spell alike."""
    return np if isinstance(array, np.ndarray) else torch


def time_to_collision(gap: Array, follower_speed: Array, leader_speed: Array) -> Array:
    """TTC_F = (x_L - x_F - l_L) / (v_F - v_L), defined only while v_F > v_L.

    Args:
        gap: bumper-to-bumper gap ``x_L - x_F - l_L`` in m (+inf: no leader).
        follower_speed: v_F in m/s.
        leader_speed: v_L in m/s (NaN: no leader).

    Returns:
        TTC in s; +inf where it is undefined (not closing in, or no leader). An
        overlap (negative gap) while closing in gives 0.
    """
    xp = _namespace(gap)
    closing = follower_speed - leader_speed
    defined = (closing > 0) & xp.isfinite(gap)
    ttc = xp.where(gap > 0, gap, xp.zeros_like(gap)) / xp.where(defined, closing, xp.ones_like(closing))
    return xp.where(defined, ttc, xp.full_like(ttc, float("inf")))


def near_collision(
    gap: Array,
    follower_speed: Array,
    leader_speed: Array,
    threshold: float = NEAR_COLLISION_GAP,
) -> Array:
    """A near collision: bumper gap below ``threshold`` while faster than the leader.

    A follower no faster than its leader is never flagged, however close (paper,
    section 3).
    """
    return (gap < threshold) & (follower_speed > leader_speed)


def onsets(flags: torch.Tensor, previous: torch.Tensor | None = None) -> torch.Tensor:
    """Where a flag rises: ``flags[k] & ~flags[k - 1]`` along the first (sub-step) dim.

    Args:
        flags: [K, S] booleans (e.g. near collisions per sub-step and slot).
        previous: [S] the flags of the step before ``flags[0]`` (the last sub-step of
            the previous interval); ``None`` counts a flag at ``k = 0`` as a rise.

    Returns:
        [K, S] booleans: a near-collision *event* is one rise.
    """
    before = torch.zeros_like(flags[:1]) if previous is None else previous.reshape(1, -1)
    return flags & ~torch.cat([before, flags[:-1]])


def event_groups(
    events: Array, speed: Array, equipped: Array, mainline: Array, at_speed: float = AT_SPEED
) -> dict[str, int]:
    """Near-collision events counted per group of :data:`EVENT_GROUPS`.

    ``at_speed`` and ``creep`` split the events by the follower's speed at its onset;
    the other four by whether the follower is equipped and on the mainline (the ramps'
    and the roundabout's arms are ``non_mainline``). Each split sums to ``events.sum()``.

    Args:
        events: [K, S] onsets of near collisions (:func:`onsets`).
        speed: [K, S] the followers' speeds, m/s.
        equipped: [S] whether each slot's vehicle has the intelligent ACC.
        mainline: [K, S] whether the follower is on the mainline.
        at_speed: m/s, the speed from which an event is at speed.

    Examples:
        >>> import torch
        >>> events = torch.tensor([[True, False], [False, True]])
        >>> speed = torch.tensor([[12.0, 0.0], [3.0, 2.0]])
        >>> groups = event_groups(events, speed, torch.tensor([True, False]), torch.tensor([[True, False]] * 2))
        >>> groups["at_speed"], groups["creep"], groups["equipped_mainline"], groups["human_non_mainline"]
        (1, 1, 1, 1)
    """
    fast = speed >= at_speed
    slots = equipped.reshape(1, -1)  # the slots' flags, broadcast over the sub-steps
    equipped_events, human_events = events & slots, events & ~slots
    masks = {
        "at_speed": events & fast,
        "creep": events & ~fast,
        "equipped_mainline": equipped_events & mainline,
        "equipped_non_mainline": equipped_events & ~mainline,
        "human_mainline": human_events & mainline,
        "human_non_mainline": human_events & ~mainline,
    }
    return {group: int(masks[group].sum()) for group in EVENT_GROUPS}


def time_headway(gap: Array, speed: Array, min_speed: float = 0.1) -> Array:
    """Time headway gap / v in s; +inf where the follower is (almost) stopped or has no leader."""
    xp = _namespace(gap)
    moving = (speed > min_speed) & xp.isfinite(gap)
    headway = gap / xp.where(moving, speed, xp.ones_like(speed))
    return xp.where(moving, headway, xp.full_like(headway, float("inf")))


def jerk(accel_start: Array, accel_end: Array, interval: float) -> Array:
    """Mean jerk over an interval, (a_end - a_start) / interval, in m/s^3."""
    if not interval > 0:
        raise ValueError(f"interval must be > 0 s, got {interval}")
    return (accel_end - accel_start) / interval


def masked_mean(values: Array, mask: Array) -> Array:
    """Mean of ``values`` where ``mask`` holds (0 when nothing is selected)."""
    if isinstance(values, np.ndarray):
        count = np.count_nonzero(mask)
        return values[mask].sum() / values.dtype.type(count) if count else values.dtype.type(0)
    count = mask.sum()
    total = torch.where(mask, values, torch.zeros_like(values)).sum()
    return torch.where(count > 0, total / count.clamp(min=1), torch.zeros_like(total))


def density(count: torch.Tensor | float, lane_length_km: float) -> torch.Tensor | float:
    """Vehicles per km per lane, given the total lane length (km) they are counted on."""
    if not lane_length_km > 0:
        raise ValueError(f"lane_length_km must be > 0, got {lane_length_km}")
    return count / lane_length_km


def travel_time(length: float, mean_speed: Array) -> Array:
    """Time to traverse ``length`` m at the space-mean speed (s); +inf at standstill.

    The paper's efficiency reward compares the mean "delay" to pass the segment with
    ``length / congested_speed``; this is that delay, estimated from the current
    space-mean speed.
    """
    if isinstance(mean_speed, torch.Tensor):
        return torch.where(
            mean_speed > 0, length / mean_speed.clamp(min=1e-6), torch.full_like(mean_speed, float("inf"))
        )
    mean_speed = np.asarray(mean_speed)
    return np.where(mean_speed > 0, length / np.maximum(mean_speed, mean_speed.dtype.type(1e-6)), np.inf)


# A vehicle at a standstill has no finite time to pass; it counts as passing at this speed.
DELAY_SPEED_FLOOR = 1.0  # m/s


def mean_delay(length: float, speed: Array, mask: Array, free_speed: float, floor: float = DELAY_SPEED_FLOOR) -> float:
    """Average delay (s) to pass ``length`` m of the vehicles where ``mask`` holds, at their current speeds.

    Each vehicle-sample takes ``length / max(v, floor)`` to pass and ``length / free_speed``
    in free flow; the delay is the mean of the difference over the masked samples (0 when
    none is masked: an empty road has no delay). The mean of times, not the time at the
    mean speed, so a queue of stopped vehicles counts in full.

    Examples:
        >>> import numpy as np
        >>> speed, mask = np.array([[30.0, 10.0, 0.0]], np.float32), np.array([[True, True, False]])
        >>> round(mean_delay(1500.0, speed, mask, 30.0), 3)  # (0 + 100) / 2
        50.0
    """
    if not floor > 0 or not free_speed > 0:
        raise ValueError(f"floor and free_speed must be > 0 m/s, got {floor} and {free_speed}")
    xp = _namespace(speed)
    pace = 1.0 / xp.maximum(speed, xp.full_like(speed, floor))  # s/m
    return float(length * masked_mean(pace, mask)) - length / free_speed if bool(mask.any()) else 0.0
