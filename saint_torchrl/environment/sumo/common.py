"""What every simulation backend shares: the record it fills, vehicle classes, collisions, errors, SUMO's binaries.

A backend (:class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation` on libsumo or
TraCI, the compiled ``native`` one) fills an :class:`IntervalRecord` per decision interval;
the base they subclass, with their settings and lifecycle, is
:class:`~saint_torchrl.environment.sumo.simulation.Simulation`.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Container, Sequence
from pathlib import Path

import numpy as np

__all__ = [
    "MAX_VEHICLES",
    "CollisionReport",
    "IntervalRecord",
    "SumoError",
    "VehicleClass",
    "VehiclePlacements",
    "find_sumo_binary",
]

# Vehicle slots by default: 1.7x the most vehicles measured in any catalogue condition
# (295 on the off-ramp at 2400 veh/h exiting under the "v1" driver; 251 on the on-ramp
# at 2200 veh/h merging under "paper-regime"; no equipped vehicle). Every per-vehicle
# tensor is this wide, so it sets the memory of a decision (README, Speed).
MAX_VEHICLES = 512
EQUIPPED_COLOR = (220, 30, 30, 255)  # RGBA of equipped vehicles in sumo-gui


class SumoError(RuntimeError):
    """SUMO refused to start or failed during a run."""


def find_sumo_binary(name: str = "sumo", explicit: str | Path | None = None) -> str:
    """Path of a SUMO executable (``sumo``, ``sumo-gui``, ``netconvert``).

    Looks at ``explicit`` (must exist), then ``$SUMO_HOME/bin``, then the eclipse-sumo
    wheel, then ``PATH``.

    Raises:
        ValueError: the binary cannot be found.
    """
    if explicit is not None:
        if Path(explicit).is_file() and os.access(explicit, os.X_OK):
            return str(explicit)
        raise ValueError(f"sumo_binary {str(explicit)!r} is not an executable file")
    candidates = []
    if os.environ.get("SUMO_HOME"):
        candidates.append(Path(os.environ["SUMO_HOME"]) / "bin" / name)
    try:
        import sumo as sumo_wheel  # the eclipse-sumo wheel

        candidates.append(Path(sumo_wheel.SUMO_HOME) / "bin" / name)
    except (ImportError, AttributeError):
        pass
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    found = shutil.which(name)
    if found:
        return found
    raise ValueError(
        f"SUMO binary {name!r} not found (looked in $SUMO_HOME/bin, the eclipse-sumo wheel "
        f"and PATH); install it with `pip install eclipse-sumo==1.28.*` or pass sumo_binary"
    )


@dataclasses.dataclass(frozen=True)
class CollisionReport:
    """One physical collision as SUMO reports it, the first time it is seen (for studies of who crashes).

    Attributes:
        time: s, the sim time of the step that first reported it.
        collider, victim: vehicle ids (the collider is the follower that drove into the victim).
        collider_type, victim_type: their vehicle type ids (``acc_*`` are equipped).
        collider_speed, victim_speed: m/s at the collision.
        lane: where it happened; kind: SUMO's collision type ("collision", "frontal", ...).
    """

    time: float
    collider: str
    victim: str
    collider_type: str
    victim_type: str
    collider_speed: float
    victim_speed: float
    lane: str
    kind: str


@dataclasses.dataclass(frozen=True)
class VehiclePlacements:
    """Where every vehicle in the network is at one moment, for drawing it (one entry per vehicle).

    Attributes:
        x, y: [N] float64, the front bumper's centre in network coordinates (m), as SUMO reports it.
        angle: [N] float64, the heading in degrees as SUMO gives it: 0 north (+y), clockwise (90 east, +x).
        length: [N] float64, m.
        equipped: [N] bool, an equipped (ACC) vehicle.

    Examples:
        >>> empty = VehiclePlacements.empty()
        >>> len(empty), empty.x.dtype, empty.equipped.dtype
        (0, dtype('float64'), dtype('bool'))
    """

    x: np.ndarray
    y: np.ndarray
    angle: np.ndarray
    length: np.ndarray
    equipped: np.ndarray

    @classmethod
    def empty(cls) -> VehiclePlacements:
        nothing = np.zeros(0)
        return cls(nothing, nothing, nothing, nothing, np.zeros(0, bool))

    @classmethod
    def from_rows(
        cls, rows: Sequence[tuple[str, float, float, float, float]], equipped_types: Container[str]
    ) -> VehiclePlacements:
        """From ``(type id, x, y, angle, length)`` per vehicle, as both backends read them."""
        if not rows:
            return cls.empty()
        types, x, y, angle, length = zip(*rows)
        return cls(
            np.asarray(x, np.float64),
            np.asarray(y, np.float64),
            np.asarray(angle, np.float64),
            np.asarray(length, np.float64),
            np.fromiter((vtype in equipped_types for vtype in types), bool, len(types)),
        )

    def __len__(self) -> int:
        return len(self.x)


@dataclasses.dataclass(frozen=True)
class VehicleClass:
    """Static facts of a vehicle type: whether it is equipped, its length, its sigma."""

    equipped: bool
    length: float
    sigma: float
    min_gap: float = 0.0


class IntervalRecord:
    """Per-sub-step vehicle arrays of one decision interval (``K`` sub-steps, ``S`` slots).

    Absent slots hold ``role = -1``; their speed/accel are NaN, gap is +inf.

    Attributes:
        speed, accel: [K, S] float32, m/s and m/s^2.
        gap: [K, S] float32, bumper-to-bumper gap to the leader in m (+inf: none in range).
        leader_speed: [K, S] float32 (NaN where there is no leader).
        leader_slot: [K, S] int32, the slot of the leader ``gap`` and ``leader_speed`` are of
            (-1: none): who follows whom, for the post-encroachment time at merges and diverges.
        role: [K, S] int8, 0 mainline, 1 non-mainline, -1 absent or outside the segment.
        collisions: [K] int64, collisions first seen at each sub-step.
        equipped_collisions: int, how many of the interval's new collisions had an equipped
            collider (the follower that drove into its victim).
        arrivals: [K] int64, vehicles that left the network (reached the end of their
            route) at each sub-step: the segment's throughput.
        equipped, length, sigma: [S] statics of the slot's vehicle.
        serial: [S] int64 id of the slot's vehicle (-1 when the slot is empty), so
            consumers can tell a vehicle from the next one that reuses its slot.
        used: the high-water mark of occupied slots this episode: every vehicle sits in
            the first ``used`` columns (free slots are reused before new ones are opened).
    """

    def __init__(self, steps: int, slots: int):
        self.speed = np.full((steps, slots), np.nan, np.float32)
        self.accel = np.full((steps, slots), np.nan, np.float32)
        self.gap = np.full((steps, slots), np.inf, np.float32)
        self.leader_speed = np.full((steps, slots), np.nan, np.float32)
        self.leader_slot = np.full((steps, slots), -1, np.int32)
        self.role = np.full((steps, slots), -1, np.int8)
        self.collisions = np.zeros(steps, np.int64)
        self.arrivals = np.zeros(steps, np.int64)
        self.equipped = np.zeros(slots, bool)
        self.length = np.zeros(slots, np.float32)
        self.sigma = np.zeros(slots, np.float32)
        self.serial = np.full(slots, -1, np.int64)
        self.used = 0  # slots [0, used) may hold vehicles; the rest are empty
        self.equipped_collisions = 0  # of the interval's new collisions, those an equipped vehicle drove into

    def clear(self, columns: int | None = None) -> None:
        """Empties the record; ``columns``: only the first ones (the rest was never written)."""
        used = slice(None) if columns is None else slice(0, columns)
        self.speed[:, used] = np.nan
        self.accel[:, used] = np.nan
        self.gap[:, used] = np.inf
        self.leader_speed[:, used] = np.nan
        self.leader_slot[:, used] = -1
        self.role[:, used] = -1
        self.collisions.fill(0)
        self.arrivals.fill(0)
        self.equipped_collisions = 0
