"""The roundabout's arms and turning movements: which exit each entering vehicle takes.

A roundabout scenario (``kind = "roundabout"``) names its arms in the order the
circulating traffic passes them (counter-clockwise under right-hand traffic), each arm
an ``(entry edge, exit edge)`` pair. A vehicle entering at arm ``i`` leaves by arm
``i + k`` (modulo the number of arms) for ``k = 1 .. arms - 1``: with four arms ``k =
1, 2, 3`` are the right turn, straight on and the left turn, and a U-turn (``k = 0``)
is never drawn. The turning shares (``TrafficDemand.turning_shares``) give the
probability of each ``k``.

The mapping onto the paper's state (section 4.1, the roundabout figure): the
circulating lanes are the mainline and the entry and exit roads the non-mainline
("merging") traffic. This module holds only the pure checks and the draw;
:mod:`~saint_torchrl.environment.scenarios` keeps the arms and
:mod:`~saint_torchrl.environment.demand` writes the trips.
"""

from __future__ import annotations

import math
from collections.abc import Container, Mapping, Sequence

import numpy as np

__all__ = ["MIN_ARMS", "check_arms", "check_turning_shares", "draw_exits", "turn_names"]

MIN_ARMS = 3  # fewer arms is a bend or a dead end, not a roundabout


def check_arms(
    kind: str, arms: object, edges: Container[str] | None = None, roads: Mapping[str, str] | None = None
) -> tuple[tuple[str, str], ...]:
    """A scenario's arms as a tuple of ``(entry, exit)`` edge-id pairs; ``ValueError`` naming the problem.

    Only a roundabout has arms; its ``entry_edge`` and ``ramp_edge`` must be an arm's
    entry and its ``exit_edge`` an arm's exit.

    Args:
        kind: the scenario's kind.
        arms: a sequence of at least :data:`MIN_ARMS` pairs of edge ids, in circulating order.
        edges: the network's edge ids, to check the names against (``None``: not checked).
        roads: the scenario's ``entry_edge``, ``exit_edge`` and ``ramp_edge`` (``None``: not checked).
    """
    if kind != "roundabout":
        if arms:
            raise ValueError(f"arms are for roundabouts; a {kind!r} scenario has none, got {arms!r}")
        return ()
    pairs = []
    if isinstance(arms, str) or not isinstance(arms, Sequence):
        raise ValueError(f"arms must be a list of [entry, exit] edge-id pairs, got {arms!r}")
    for arm in arms:
        if isinstance(arm, str) or not isinstance(arm, Sequence) or len(arm) != 2:
            raise ValueError(f"every arm must be an [entry, exit] pair of edge ids, got {arm!r}")
        if not all(isinstance(edge, str) for edge in arm):
            raise ValueError(f"every arm must be an [entry, exit] pair of edge ids (strings), got {arm!r}")
        pairs.append((arm[0], arm[1]))
    if len(pairs) < MIN_ARMS:
        raise ValueError(f"a roundabout needs at least {MIN_ARMS} arms, got {len(pairs)}")
    names = [edge for pair in pairs for edge in pair]
    if len(set(names)) != len(names):
        raise ValueError(f"arms name an edge twice: {pairs}")
    if edges is not None:
        unknown = [edge for edge in names if edge not in edges]
        if unknown:
            raise ValueError(f"arms name {unknown}, which are not edges of the network")
    entries, exits = [entry for entry, _ in pairs], [exit for _, exit in pairs]
    for field, allowed in (("entry_edge", entries), ("ramp_edge", entries), ("exit_edge", exits)):
        if roads is not None and roads[field] not in allowed:
            raise ValueError(f"{field} {roads[field]!r} must be one of the arms' {allowed}")
    return tuple(pairs)


def turn_names(arms: int) -> tuple[str, ...]:
    """Readable names of the exits ``k = 1 .. arms - 1`` after the entry (right, straight, left with 4 arms)."""
    if arms == 4:
        return ("right", "straight", "left")
    return tuple(f"exit {k}" for k in range(1, arms))


def check_turning_shares(shares: object, arms: int) -> None:
    """``ValueError`` unless ``shares`` are ``arms - 1`` non-negative numbers summing to 1.

    Args:
        shares: the probability of leaving by the ``k``-th exit after the entry, ``k = 1 ..``.
        arms: the roundabout's number of arms.
    """
    expected = arms - 1
    described = ", ".join(turn_names(arms))
    if isinstance(shares, str) or not isinstance(shares, Sequence) or len(shares) != expected:
        raise ValueError(f"turning_shares must be {expected} shares ({described}) for {arms} arms, got {shares!r}")
    for share in shares:
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not math.isfinite(share) or share < 0:
            raise ValueError(f"turning_shares must be numbers in [0, 1], got {tuple(shares)}")
    if abs(sum(shares) - 1.0) > 1e-6:
        raise ValueError(f"turning_shares must sum to 1, got {tuple(shares)} (sum {sum(shares):g})")


def draw_exits(entry: int, count: int, shares: Sequence[float], arms: int, rng: np.random.Generator) -> np.ndarray:
    """The arm index each of ``count`` vehicles entering at arm ``entry`` leaves by (never ``entry``).

    Examples:
        >>> rng = np.random.default_rng(0)
        >>> exits = draw_exits(3, 1000, (0.25, 0.5, 0.25), 4, rng)
        >>> sorted(set(exits.tolist()))  # arm 3's right turn is arm 0, straight on arm 1, left arm 2
        [0, 1, 2]
        >>> round(float((exits == 1).mean()), 1)
        0.5
    """
    offsets = rng.choice(np.arange(1, arms), size=count, p=np.asarray(shares, float) / sum(shares))
    return (entry + offsets) % arms
