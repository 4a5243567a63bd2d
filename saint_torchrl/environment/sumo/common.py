"""What every simulation backend shares: the record it fills, vehicle classes, errors, the command line.

A backend (:class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation` on libsumo or
TraCI, the compiled ``native`` one) fills an :class:`IntervalRecord` per decision interval;
:class:`Simulation` is the base they share (validation, the SUMO command line, which
library a process holds).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import weakref
from collections.abc import Container, Mapping, Sequence
from pathlib import Path

import numpy as np

__all__ = [
    "MAX_VEHICLES",
    "CollisionReport",
    "IntervalRecord",
    "Simulation",
    "SumoError",
    "VehicleClass",
    "VehiclePlacements",
    "close_libsumo",
    "find_sumo_binary",
    "libsumo_simulation",
]

# Vehicle slots by default: 1.7x the most vehicles measured in any catalogue condition
# (295 on the off-ramp at 2400 veh/h exiting under the "v1" driver; 251 on the on-ramp
# at 2200 veh/h merging under "paper-regime"; no equipped vehicle). Every per-vehicle
# tensor is this wide, so it sets the memory of a decision (README, Speed).
MAX_VEHICLES = 512
EQUIPPED_COLOR = (220, 30, 30, 255)  # RGBA of equipped vehicles in sumo-gui
# The simulation holding each in-process SUMO library (libsumo's Python module and the
# native extension are separate copies of SUMO, one simulation each per process). Weak
# references: an env dropped without close() is collected, closes SUMO in __del__ and
# frees the process for the next.
_owners: dict[str, weakref.ref[Simulation]] = {}


def process_simulation(library: str = "libsumo") -> Simulation | None:
    """The simulation that holds this process's in-process ``library``, or ``None`` (it is free)."""
    reference = _owners.get(library)
    owner = reference() if reference is not None else None
    return owner if owner is not None and owner.running else None


def claim_process_simulation(library: str, simulation: Simulation) -> None:
    """Records ``simulation`` as the holder of ``library``, or raises if another one holds it."""
    owner = process_simulation(library)
    if owner is not None and owner is not simulation:
        raise SumoError(
            f"{library} runs one simulation per process and another one is open: close it first "
            "(saint_torchrl.environment.sumo.close_libsumo() closes whichever it is), use "
            "backend='traci', or run envs in separate processes (ParallelEnv)"
        )
    _owners[library] = weakref.ref(simulation)


def release_process_simulation(library: str, simulation: Simulation) -> None:
    """Forgets ``simulation`` as the holder of ``library`` (if it is)."""
    reference = _owners.get(library)
    if reference is not None and reference() is simulation:
        del _owners[library]


def libsumo_simulation() -> Simulation | None:
    """The simulation that holds this process's libsumo, or ``None`` (libsumo is free)."""
    return process_simulation("libsumo")


def close_libsumo() -> None:
    """Closes whatever simulations hold this process's in-process SUMO (e.g. ones a notebook lost track of)."""
    for library in list(_owners):
        owner = process_simulation(library)
        if owner is not None:
            owner.close()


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


class Simulation:
    """What the env needs of a SUMO simulation, whatever drives it; restarted (or reloaded) per episode.

    Subclasses implement the lifecycle and the interval (:meth:`start`, :meth:`close`,
    :meth:`set_equipped_gap`, :meth:`run_interval`, :meth:`statistic`,
    :meth:`vehicle_positions`, :meth:`vehicle_placements`); this base validates the settings and writes the SUMO
    command line, so every backend runs the same simulation.

    Args:
        net_file: the network.
        lane_roles: lane id -> 0 mainline / 1 non-mainline; other lanes are outside.
        vehicle_classes: vehicle type id -> :class:`VehicleClass`.
        gui: run ``sumo-gui`` (backends that support it: TraCI).
        sumo_binary: explicit path of the ``sumo``/``sumo-gui`` executable.
        step_length: sim step in s.
        max_vehicles: slots; exceeding them raises instead of dropping vehicles.
        leader_lookahead: m, how far ahead SUMO searches each vehicle's leader.
        time_to_teleport: s, SUMO's ``--time-to-teleport`` (-1 disables teleports).
        extra_args: more SUMO command-line options.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import make_simulation
        >>> scenario = Scenario.load("onramp")
        >>> sim = make_simulation("libsumo", scenario.net_file, scenario.lane_roles(), {})
        >>> sim.command("episode.rou.xml", seed=7)[3:5]
        ['--route-files', 'episode.rou.xml']
        >>> sim.running
        False
    """

    backend: str = ""  # the name make_simulation knows this backend by (an instance may say which it drives)
    supports_gui: bool = False
    display: str | None = None  # the X display sumo-gui opens (None: $DISPLAY), where a backend has a GUI

    def __init__(
        self,
        net_file: str | Path,
        lane_roles: Mapping[str, int],
        vehicle_classes: Mapping[str, VehicleClass],
        *,
        gui: bool = False,
        sumo_binary: str | Path | None = None,
        step_length: float = 0.1,
        max_vehicles: int = MAX_VEHICLES,
        leader_lookahead: float = 250.0,
        time_to_teleport: float = 300.0,
        extra_args: Sequence[str] = (),
    ):
        if gui and not self.supports_gui:
            raise ValueError(f"gui=True needs backend='traci' ({self.backend} has no GUI)")
        if not max_vehicles >= 1:
            raise ValueError(f"max_vehicles must be >= 1, got {max_vehicles}")
        if not leader_lookahead > 0:
            raise ValueError(f"leader_lookahead must be > 0 m, got {leader_lookahead}")
        self.net_file = str(net_file)
        self.lane_roles = dict(lane_roles)
        self.vehicle_classes = dict(vehicle_classes)
        self.gui = gui
        self.binary = find_sumo_binary("sumo-gui" if gui else "sumo", sumo_binary)
        self.step_length = step_length
        self.max_vehicles = int(max_vehicles)
        self.leader_lookahead = float(leader_lookahead)
        self.time_to_teleport = time_to_teleport
        self.extra_args = tuple(extra_args)
        # every collision of the episode, once, as SUMO reported it (emptied at start())
        self.collision_log: list[CollisionReport] = []

    def command(self, route_file: str | Path, seed: int) -> list[str]:
        """The SUMO command line for one episode."""
        args = [
            self.binary,
            "--net-file",
            self.net_file,
            "--route-files",
            str(route_file),
            "--step-length",
            repr(self.step_length),
            "--seed",
            str(int(seed)),
            # count only physical overlap (minGap changes would create phantom collisions)
            "--collision.mingap-factor",
            "0",
            "--collision.action",
            "warn",
            "--collision.check-junctions",
            "true",
            "--time-to-teleport",
            repr(float(self.time_to_teleport)),
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
        ]
        if self.gui:  # a fixed window size, so screenshots are the same on every display
            args += ["--start", "true", "--quit-on-end", "true", "--window-size", "1200,480"]
        return args + list(self.extra_args)

    @property
    def equipped_types(self) -> list[str]:
        return [name for name, cls in self.vehicle_classes.items() if cls.equipped]

    def _equipped_colliders(self, start: int) -> int:
        """How many collisions logged since ``collision_log[start]`` an equipped vehicle caused.

        A vehicle given a gap of its own (:meth:`set_vehicle_gaps`) drives a type of its own,
        which SUMO names ``<type>@<vehicle>``: it counts as the type it was copied from.
        """
        equipped = set(self.equipped_types)
        return sum(report.collider_type.split("@", 1)[0] in equipped for report in self.collision_log[start:])

    # ----------------------------------------------------------------- what a backend implements
    @property
    def running(self) -> bool:
        raise NotImplementedError

    @property
    def time(self) -> float:
        """The simulation time in s."""
        raise NotImplementedError

    def start(self, route_file: str | Path, seed: int) -> None:
        """Starts SUMO on a route file, or reloads the running one."""
        raise NotImplementedError

    def close(self) -> None:
        """Closes SUMO. Safe to call twice, or before :meth:`start`."""
        raise NotImplementedError

    def set_equipped_gap(self, gap: float) -> None:
        """Commands every equipped vehicle, present and future, to hold ``gap`` metres."""
        raise NotImplementedError

    def run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; SUMO's failures raise :class:`SumoError`."""
        raise NotImplementedError

    def set_vehicle_gaps(self, slots: np.ndarray, gaps: np.ndarray) -> None:
        """Commands the equipped vehicles in record columns ``slots`` to hold ``gaps`` metres each, until they leave.

        Written as each vehicle's own ``minGap`` (SUMO gives it a vehicle type of its own, a
        copy of its type): from then on :meth:`set_equipped_gap` no longer reaches it. A vehicle
        already holding the gap asked (its own, or the equipped types' while it has none) is
        left alone, so asking every vehicle for the equipped types' gap changes nothing.

        Raises:
            ValueError: a slot holds no equipped vehicle that is still in the network.
        """
        raise NotImplementedError

    def present_serials(self) -> np.ndarray:
        """[S] int64: the serial of the vehicle in each record column now (after the last interval), -1 where none."""
        raise NotImplementedError

    def vehicle_id(self, serial: int) -> str:
        """SUMO's id of the vehicle with episode serial ``serial`` (``IntervalRecord.serial``)."""
        raise NotImplementedError

    def lane_positions(self, slots: Sequence[int]) -> list[tuple[str, float]]:
        """(lane id, position on the lane in m) now of the vehicle in each record column of ``slots``.

        ``("", nan)`` for a column that holds no vehicle in the network (one that left in the
        last interval).
        """
        raise NotImplementedError

    def statistic(self, name: str) -> int:
        """One of SUMO's running totals of this episode, e.g. ``"teleports.total"``."""
        raise NotImplementedError

    def vehicle_positions(self, edges: Container[str]) -> list[tuple[str, int, float, float]]:
        """(edge, lane index, position on the lane in m, speed in m/s) of every vehicle on ``edges``."""
        raise NotImplementedError

    def vehicle_placements(self) -> VehiclePlacements:
        """Where every vehicle in the network is now (junctions included), for drawing it."""
        raise NotImplementedError

    # ----------------------------------------------------------------- the GUI (TraCI with gui=True)
    def request_screenshot(self, path: str | Path, view: str = "View #0") -> None:
        """Saves sumo-gui's view to ``path`` at the last sub-step of the next interval."""
        raise ValueError("screenshots need sumo-gui: build the simulation with gui=True (backend='traci')")

    def set_gui_view(
        self, *, zoom: float | None = None, offset: tuple[float, float] | None = None, view: str = "View #0"
    ) -> None:
        """Zooms (percent) and centres (x, y in m) sumo-gui's ``view``."""
        raise ValueError("the view needs sumo-gui: build the simulation with gui=True (backend='traci')")

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
