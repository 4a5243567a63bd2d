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
    "deceleration_rate_to_avoid_crash",
    "grouped_sums",
    "hard_braking",
    "modified_drac",
    "post_encroachment_times",
    "ttc_exposure",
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


def grouped_sums(
    values: Array, speed: Array, equipped: Array, mainline: Array, at_speed: float = AT_SPEED
) -> dict[str, float]:
    """``values`` ([K, S]: counts, flags or seconds per vehicle-sub-step) summed per group of :data:`EVENT_GROUPS`.

    What :func:`event_groups` does for events, for any per-vehicle-sub-step quantity (the time
    exposed to a low TTC, its integral, ...): split by the vehicle's speed at that sub-step and
    by who and where it is. Each split sums to ``values.sum()``.

    Examples:
        >>> import numpy as np
        >>> tet = np.array([[0.1, 0.0], [0.1, 0.1]])
        >>> speed = np.array([[12.0, 0.0], [3.0, 2.0]])
        >>> sums = grouped_sums(tet, speed, np.array([True, False]), np.array([[True, False]] * 2))
        >>> round(sums["at_speed"], 3), round(sums["creep"], 3), round(sums["human_non_mainline"], 3)
        (0.1, 0.2, 0.1)
    """
    xp = _namespace(values)
    fast = speed >= at_speed
    slots = equipped.reshape(1, -1)  # the slots' flags, broadcast over the sub-steps
    zero = xp.zeros_like(values)
    masks = {
        "at_speed": fast,
        "creep": ~fast,
        "equipped_mainline": slots & mainline,
        "equipped_non_mainline": slots & ~mainline,
        "human_mainline": ~slots & mainline,
        "human_non_mainline": ~slots & ~mainline,
    }
    return {group: float(xp.where(masks[group], values, zero).sum()) for group in EVENT_GROUPS}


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


def deceleration_rate_to_avoid_crash(gap: Array, follower_speed: Array, leader_speed: Array) -> Array:
    """DRAC = 0.5 (v_F - v_L)^2 / gap in m/s^2 while closing in: SUMO's SSM device's definition.

    The constant deceleration the follower needs to match its leader's speed before the gap
    closes, the leader keeping its speed. 0 where it is not closing in or has no leader (it
    never warns); +inf where the bumpers overlap while closing in.

    Examples:
        >>> import numpy as np
        >>> gap, follower, leader = np.array([10.0, 10.0, 0.0]), np.array([20.0, 5.0, 3.0]), np.array([12.0, 8.0, 1.0])
        >>> deceleration_rate_to_avoid_crash(gap, follower, leader)
        array([3.2, 0. , inf])
    """
    xp = _namespace(gap)
    closing = follower_speed - leader_speed
    defined = (closing > 0) & xp.isfinite(gap)
    overlap = defined & (gap <= 0)
    if xp is np:  # the env's path: divide only where defined (fewer passes than the masked form)
        drac = np.zeros_like(gap)
        np.divide(0.5 * closing * closing, gap, out=drac, where=defined & ~overlap)
        drac[overlap] = np.inf
        return drac  # pyright: ignore[reportReturnType]  (numpy in, numpy out)
    drac = 0.5 * closing * closing / xp.where(defined & ~overlap, gap, xp.ones_like(gap))
    return xp.where(overlap, xp.full_like(drac, float("inf")), xp.where(defined, drac, xp.zeros_like(drac)))


def modified_drac(ttc: Array, follower_speed: Array, leader_speed: Array, reaction_time: float) -> Array:
    """MDRAC = 0.5 (v_F - v_L) / (TTC - reaction_time) in m/s^2: DRAC for a follower that reacts late.

    The deceleration needed when braking starts only after ``reaction_time`` (SUMO's SSM
    ``--device.ssm.mdrac.prt``, default 1 s). 0 where it is not closing in (TTC +inf). Where
    TTC <= reaction_time no braking after the reaction avoids the crash: +inf here, where SUMO
    applies the formula as it stands and reports a *negative* value (tests/environment/test_ssm_oracle.py
    asserts exactly that difference).

    Examples:
        >>> import numpy as np
        >>> modified_drac(np.array([3.0, 0.5, np.inf]), np.array([20.0, 20.0, 5.0]), np.array([12.0, 12.0, 8.0]), 1.0)
        array([ 2., inf,  0.])
    """
    if not reaction_time >= 0:
        raise ValueError(f"reaction_time must be >= 0 s, got {reaction_time}")
    xp = _namespace(ttc)
    closing = follower_speed - leader_speed
    defined = xp.isfinite(ttc) & (closing > 0)
    late = defined & (ttc <= reaction_time)
    if xp is np:  # the env's path, as in deceleration_rate_to_avoid_crash
        mdrac = np.zeros_like(ttc)
        np.divide(0.5 * closing, ttc - reaction_time, out=mdrac, where=defined & ~late)
        mdrac[late] = np.inf
        return mdrac  # pyright: ignore[reportReturnType]  (numpy in, numpy out)
    mdrac = 0.5 * closing / xp.where(defined & ~late, ttc - reaction_time, xp.ones_like(ttc))
    return xp.where(late, xp.full_like(mdrac, float("inf")), xp.where(defined, mdrac, xp.zeros_like(mdrac)))


def ttc_exposure(ttc: Array, threshold: float) -> tuple[Array, Array]:
    """Where TTC is at or below ``threshold``, and by how much: TET's and TIT's integrands.

    Minderhoud & Bovy (2001): the time exposed TTC (TET) is the time with 0 <= TTC <= tau,
    the time integrated TTC (TIT) the integral of tau - TTC over it; multiply the sums over
    sub-steps by the step length (s) to get them in s and s^2.

    Returns:
        (exposed, shortfall): booleans, and ``threshold - TTC`` where exposed (0 elsewhere), in s.

    Examples:
        >>> import numpy as np
        >>> exposed, shortfall = ttc_exposure(np.array([0.5, 1.5, 3.0, np.inf]), 1.5)
        >>> exposed.tolist(), shortfall.tolist()
        ([True, True, False, False], [1.0, 0.0, 0.0, 0.0])
    """
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0 s, got {threshold}")
    xp = _namespace(ttc)
    exposed = (ttc >= 0) & (ttc <= threshold)
    return exposed, xp.where(exposed, threshold - ttc, xp.zeros_like(ttc))


def hard_braking(accel: Array, threshold: float) -> Array:
    """Where a vehicle decelerates harder than ``threshold`` (m/s^2, a positive magnitude).

    Examples:
        >>> import numpy as np
        >>> hard_braking(np.array([-4.0, -3.0, 1.0]), 3.0).tolist()
        [True, False, False]
    """
    if not threshold > 0:
        raise ValueError(f"threshold must be a deceleration > 0 m/s^2, got {threshold}")
    return accel < -threshold


def post_encroachment_times(
    mainline: np.ndarray,
    valid: np.ndarray,
    leader_slot: np.ndarray,
    gap: np.ndarray,
    speed: np.ndarray,
    leader_speed: np.ndarray,
) -> np.ndarray:
    """PET of every merge and diverge: a vehicle's change between a non-mainline and a mainline lane.

    Our merges and diverges are lane changes (the on-ramp's acceleration lane, the off-ramp's
    and the roundabout's turns), which SUMO's SSM device does not see as conflicts with a
    conflict area (it reports no PET on these networks), so the conflict area here is the
    point where the changing vehicle crosses into its new stream, and the times either side of
    it are extrapolated at constant speed from the sub-step of the change:

    - a merge (non-mainline to mainline at sub-step k): the new leader's rear left that point
      ``gap / v_leader`` ago, and the new follower (the vehicle whose leader the merger now
      is) reaches the merger's rear in ``gap_follower / v_follower``;
    - a diverge (mainline to non-mainline at k): the follower it had on the mainline at
      k - 1 reaches the point the diverging vehicle's rear was at in ``gap_follower / v_follower``.

    The PET of the event is the smallest of these (+inf where no partner moves towards it).

    Args:
        mainline: [K + 1, S] booleans, the vehicle on a mainline lane; row 0 is the sub-step
            before the interval (the previous interval's last).
        valid: [K + 1, S] booleans, the slot holds a vehicle (row 0: invalid where the slot's
            vehicle changed since).
        leader_slot: [K + 1, S] the slot of each vehicle's leader (-1: none).
        gap: [K + 1, S] float32, m, the bumper gap to the leader (+inf: none).
        speed: [K + 1, S] float32, m/s.
        leader_speed: [K + 1, S] float32, m/s.

    Returns:
        [K, S] float32: the PET in s at the sub-step and slot of the vehicle that changed, +inf elsewhere.

    Examples:
        >>> import numpy as np
        >>> mainline = np.array([[False, True, True], [True, True, True]])  # slot 0 merges at k = 1
        >>> valid = np.ones((2, 3), bool)
        >>> leader = np.array([[-1, -1, 1], [1, -1, 0]])  # after it: 0 follows 1, 2 follows 0
        >>> gap = np.array([[np.inf, np.inf, 40.0], [20.0, np.inf, 15.0]], np.float32)
        >>> speed = np.full((2, 3), 20.0, np.float32)
        >>> post_encroachment_times(mainline, valid, leader, gap, speed, speed).tolist()  # min(20/20, 15/20)
        [[0.75, inf, inf]]
    """
    steps = mainline.shape[0] - 1
    pet = np.full((steps, mainline.shape[1]), np.inf, np.float32)
    changed = valid[1:] & valid[:-1] & (mainline[1:] != mainline[:-1])
    for k, slot in zip(*np.nonzero(changed)):
        row = k + 1  # the sub-step of the change in the [K + 1] arrays
        times = []
        if mainline[row, slot]:  # a merge: its new leader, then its new follower
            if np.isfinite(gap[row, slot]) and leader_speed[row, slot] > 0:
                times.append(gap[row, slot] / leader_speed[row, slot])
            partner_row = row
        else:  # a diverge: the follower it leaves behind on the mainline
            partner_row = row - 1
        followers = np.flatnonzero((leader_slot[partner_row] == slot) & valid[partner_row])
        moving = followers[speed[partner_row, followers] > 0]
        times.extend(gap[partner_row, moving] / speed[partner_row, moving])
        if times:
            pet[k, slot] = np.float32(min(times))
    return pet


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
