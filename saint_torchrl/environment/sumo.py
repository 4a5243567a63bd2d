"""The simulator boundary: the only module that talks to libsumo or TraCI.

:class:`SumoSimulation` starts SUMO (libsumo in-process by default, TraCI over a socket
when asked, ``sumo-gui`` through TraCI), subscribes every vehicle once at departure and
reads all of them per sim step from the subscription results into fixed-size arrays
(:class:`IntervalRecord`): no per-vehicle getter calls on the hot path. Vehicles keep
their array slot from departure to the end of the decision interval in which they
arrive, so a slot means one vehicle for a whole interval.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import os
import shutil
import time
import weakref
from collections.abc import Container, Mapping, Sequence
from itertools import repeat
from operator import itemgetter
from pathlib import Path

import numpy as np

__all__ = [
    "MAX_VEHICLES",
    "IntervalRecord",
    "SumoError",
    "SumoSimulation",
    "VehicleClass",
    "close_libsumo",
    "find_sumo_binary",
    "libsumo_simulation",
]

logger = logging.getLogger(__name__)

# traci.constants values, fixed by the TraCI protocol (kept here so importing this
# module does not import traci).
VAR_SPEED, VAR_ACCELERATION, VAR_LANE_ID, VAR_LEADER = 0x40, 0x72, 0x51, 0x68
VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS = 0x74, 0x7A
VEHICLE_VARIABLES = (VAR_SPEED, VAR_ACCELERATION, VAR_LANE_ID, VAR_LEADER)
_READERS = tuple(map(itemgetter, VEHICLE_VARIABLES))  # a vehicle's subscription dict -> one variable
BACKENDS = ("libsumo", "traci")
# Vehicle slots by default: 1.7x the most vehicles measured in any catalogue condition
# (295 on the off-ramp at 2400 veh/h exiting under the "v1" driver; 251 on the on-ramp
# at 2200 veh/h merging under "paper-regime"; no equipped vehicle). Every per-vehicle
# tensor is this wide, so it sets the memory of a decision (README, Speed).
MAX_VEHICLES = 512
EQUIPPED_COLOR = (220, 30, 30, 255)  # RGBA of equipped vehicles in sumo-gui
NO_LEADER = ("", -1.0)  # libsumo reports this; TraCI reports None
_label_counter = itertools.count()
# The simulation that holds libsumo (one per process). A weak reference: an env dropped
# without close() is collected, closes SUMO in __del__ and frees the process for the next.
_libsumo_owner: weakref.ref[SumoSimulation] | None = None


def libsumo_simulation() -> SumoSimulation | None:
    """The simulation that holds this process's libsumo, or ``None`` (libsumo is free)."""
    owner = _libsumo_owner() if _libsumo_owner is not None else None
    return owner if owner is not None and owner.running else None


def close_libsumo() -> None:
    """Closes whatever simulation holds this process's libsumo (e.g. one a notebook lost track of)."""
    owner = libsumo_simulation()
    if owner is not None:
        owner.close()


class _LaneRoles(dict):
    """lane id -> role, -1 for any other lane; lookups stay in C for the lanes it holds."""

    def __missing__(self, lane: str) -> int:
        return -1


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
        role: [K, S] int8, 0 mainline, 1 non-mainline, -1 absent or outside the segment.
        collisions: [K] int64, collisions first seen at each sub-step.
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
        self.role = np.full((steps, slots), -1, np.int8)
        self.collisions = np.zeros(steps, np.int64)
        self.arrivals = np.zeros(steps, np.int64)
        self.equipped = np.zeros(slots, bool)
        self.length = np.zeros(slots, np.float32)
        self.sigma = np.zeros(slots, np.float32)
        self.serial = np.full(slots, -1, np.int64)
        self.used = 0  # slots [0, used) may hold vehicles; the rest are empty

    def clear(self, columns: int | None = None) -> None:
        """Empties the record; ``columns``: only the first ones (the rest was never written)."""
        used = slice(None) if columns is None else slice(0, columns)
        self.speed[:, used] = np.nan
        self.accel[:, used] = np.nan
        self.gap[:, used] = np.inf
        self.leader_speed[:, used] = np.nan
        self.role[:, used] = -1
        self.collisions.fill(0)
        self.arrivals.fill(0)


class SumoSimulation:
    """One SUMO simulation, restarted (or reloaded) per episode.

    Args:
        net_file: the network.
        lane_roles: lane id -> 0 mainline / 1 non-mainline; other lanes are outside.
        vehicle_classes: vehicle type id -> :class:`VehicleClass`.
        backend: ``"libsumo"`` (in-process, fast; one simulation per process) or
            ``"traci"`` (socket; several per process, and the GUI).
        gui: run ``sumo-gui`` (TraCI backend only).
        sumo_binary: explicit path of the ``sumo``/``sumo-gui`` executable.
        step_length: sim step in s.
        max_vehicles: slots; exceeding them raises instead of dropping vehicles.
        leader_lookahead: m, how far ahead SUMO searches each vehicle's leader.
        time_to_teleport: s, SUMO's ``--time-to-teleport`` (-1 disables teleports).
        extra_args: more SUMO command-line options.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import SumoSimulation, IntervalRecord
        >>> scenario = Scenario.load("onramp")
        >>> sim = SumoSimulation(scenario.net_file, scenario.lane_roles(), {})
        >>> sim.start(route_file, seed=7)  # doctest: +SKIP
        >>> record = IntervalRecord(10, sim.max_vehicles)
        >>> sim.run_interval(record)  # doctest: +SKIP
        >>> sim.close()
    """

    def __init__(
        self,
        net_file: str | Path,
        lane_roles: Mapping[str, int],
        vehicle_classes: Mapping[str, VehicleClass],
        *,
        backend: str = "libsumo",
        gui: bool = False,
        sumo_binary: str | Path | None = None,
        step_length: float = 0.1,
        max_vehicles: int = MAX_VEHICLES,
        leader_lookahead: float = 250.0,
        time_to_teleport: float = 300.0,
        extra_args: Sequence[str] = (),
    ):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if gui and backend != "traci":
            raise ValueError("gui=True needs backend='traci' (libsumo has no GUI)")
        if not max_vehicles >= 1:
            raise ValueError(f"max_vehicles must be >= 1, got {max_vehicles}")
        if not leader_lookahead > 0:
            raise ValueError(f"leader_lookahead must be > 0 m, got {leader_lookahead}")
        self.net_file = str(net_file)
        self.lane_roles = dict(lane_roles)
        self._roles = _LaneRoles(self.lane_roles)
        self.vehicle_classes = dict(vehicle_classes)
        self.backend = backend
        self.gui = gui
        self.binary = find_sumo_binary("sumo-gui" if gui else "sumo", sumo_binary)
        self.step_length = step_length
        self.max_vehicles = int(max_vehicles)
        self.leader_lookahead = float(leader_lookahead)
        self.time_to_teleport = time_to_teleport
        self.extra_args = tuple(extra_args)
        self._api = None
        self._traci_label: str | None = None
        self._leader_parameter = None
        self._equipped_gap = float("nan")
        self._screenshot: tuple[str, str] | None = None  # (path, view) requested for the next interval
        self._reset_vehicle_state()

    # ----------------------------------------------------------------- lifecycle
    def _reset_vehicle_state(self) -> None:
        self._slot_of: dict[str, int] = {}
        self._free = list(range(self.max_vehicles - 1, -1, -1))
        self._leaving: list[int] = []
        self._collided: set[tuple[str, str]] = set()
        self._next_serial = 0
        self._used = 0
        self._min_gap = np.zeros(self.max_vehicles, np.float32)
        self._equipped = np.zeros(self.max_vehicles, bool)
        self._length = np.zeros(self.max_vehicles, np.float32)
        self._sigma = np.zeros(self.max_vehicles, np.float32)
        self._serial = np.full(self.max_vehicles, -1, np.int64)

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
    def running(self) -> bool:
        return self._api is not None

    def start(self, route_file: str | Path, seed: int) -> None:
        """Starts SUMO on a route file, or reloads the running one (faster than restart)."""
        global _libsumo_owner
        command = self.command(route_file, seed)
        if self._api is not None:
            try:
                self._api.load(command[1:])
            except Exception as error:  # the previous simulation died: start a fresh one
                logger.warning("reloading SUMO failed (%s); starting a new simulation", error)
                self.close()
        try:
            if self._api is None:
                if self.backend == "libsumo":
                    owner = libsumo_simulation()
                    if owner is not None and owner is not self:
                        raise SumoError(
                            "libsumo runs one simulation per process and another one is open: "
                            "close it first (saint_torchrl.environment.sumo.close_libsumo() closes "
                            "whichever it is), use backend='traci', or run envs in separate "
                            "processes (ParallelEnv)"
                        )
                    import libsumo

                    libsumo.start(command)
                    self._api, _libsumo_owner = libsumo, weakref.ref(self)
                    self._leader_parameter = self.leader_lookahead
                else:
                    import traci

                    self._traci_label = f"saint-{os.getpid()}-{next(_label_counter)}"
                    traci.start(command, label=self._traci_label)
                    self._api = traci.getConnection(self._traci_label)
                    self._leader_parameter = ("d", self.leader_lookahead)
        except SumoError:
            raise
        except Exception as error:  # TraCIException, FatalTraCIError, OSError
            self._api = None
            if _libsumo_owner is not None and _libsumo_owner() is self:
                _libsumo_owner = None
            raise SumoError(f"SUMO failed to start: {error}\ncommand: {' '.join(command)}") from error
        self._reset_vehicle_state()
        # the route file sets the equipped types' minGap again: forget what was commanded
        self._equipped_gap = float("nan")
        self.api.simulation.subscribe([VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS])
        if self.gui:  # equipped vehicles stand out (red; the others keep SUMO's yellow)
            for vtype in self.equipped_types:
                self.api.vehicletype.setColor(vtype, EQUIPPED_COLOR)

    def close(self) -> None:
        """Closes SUMO. Safe to call twice, or before :meth:`start`."""
        global _libsumo_owner
        if self._api is None:
            return
        try:
            self._api.close()
        except Exception as error:  # a crashed SUMO cannot be closed twice
            logger.debug("ignoring error while closing SUMO: %s", error)
        finally:
            self._api = None
            if _libsumo_owner is not None and _libsumo_owner() is self:
                _libsumo_owner = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ----------------------------------------------------------------- control
    @property
    def api(self):
        """The libsumo module or TraCI connection, for scripted scenarios and custom control.

        Raises:
            RuntimeError: before :meth:`start`.
        """
        if self._api is None:
            raise RuntimeError("SUMO is not running: call start() first")
        return self._api

    @property
    def time(self) -> float:
        return self.api.simulation.getTime()

    @property
    def equipped_types(self) -> list[str]:
        return [name for name, cls in self.vehicle_classes.items() if cls.equipped]

    def set_equipped_gap(self, gap: float) -> None:
        """Commands every equipped vehicle, present and future, to hold ``gap`` metres.

        Written as the ``minGap`` of the equipped vehicle types (one call per type, not
        per vehicle): SUMO's ACC model then regulates the bumper gap to it.
        """
        if gap == self._equipped_gap:
            return
        try:
            for vtype in self.equipped_types:
                self.api.vehicletype.setMinGap(vtype, gap)
        except Exception as error:  # a dead simulation: closed, as run_interval does
            self.close()
            raise SumoError(f"SUMO failed while setting the gap: {type(error).__name__}: {error}") from error
        self._equipped_gap = gap
        self._min_gap[self._equipped] = gap

    # ----------------------------------------------------------------- stepping
    def _admit(self, vehicle: str) -> None:
        if not self._free:
            raise SumoError(
                f"more than max_vehicles={self.max_vehicles} vehicles are in the simulation; "
                f"raise max_vehicles (vehicles are never dropped silently)"
            )
        slot = self._free.pop()
        self._used = max(self._used, slot + 1)
        self._slot_of[vehicle] = slot
        api = self.api
        api.vehicle.subscribe(vehicle, VEHICLE_VARIABLES, 0.0, 2.0**31, {VAR_LEADER: self._leader_parameter})
        cls = self.vehicle_classes.get(api.vehicle.getTypeID(vehicle))
        if cls is None:  # a type this package did not write: read it once
            cls = VehicleClass(False, api.vehicle.getLength(vehicle), 0.0, api.vehicle.getMinGap(vehicle))
        self._equipped[slot] = cls.equipped
        self._length[slot] = cls.length
        self._sigma[slot] = cls.sigma
        if cls.equipped and self._equipped_gap == self._equipped_gap:  # not NaN: a gap was commanded
            self._min_gap[slot] = self._equipped_gap
        else:
            self._min_gap[slot] = api.vehicle.getMinGap(vehicle) if cls.equipped else cls.min_gap
        self._serial[slot] = self._next_serial
        self._next_serial += 1

    def request_screenshot(self, path: str | Path, view: str = "View #0") -> None:
        """Saves sumo-gui's view to ``path`` at the last sub-step of the next interval.

        SUMO writes a requested screenshot at the next simulation step, so the request is
        made just before the interval's last step: the file shows the decision's end.

        Raises:
            ValueError: without ``gui=True``.
        """
        if not self.gui:
            raise ValueError("screenshots need sumo-gui: build the simulation with gui=True (backend='traci')")
        self._screenshot = (str(path), view)

    def run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; frees the slots of arrived vehicles.

        Any failure of SUMO's (a libsumo exception, a lost TraCI connection, a dead
        process) closes the simulation and is raised as :class:`SumoError` with the sim
        time; the next :meth:`start` begins a fresh simulation.
        """
        time_before = self._sim_time
        try:
            self._run_interval(record)
        except SumoError:
            self.close()
            raise
        except Exception as error:  # TraCIException, FatalTraCIError, OSError, ...
            self.close()
            raise SumoError(
                f"SUMO failed between t={time_before:g} s and the next decision: {type(error).__name__}: {error}"
            ) from error

    @property
    def _sim_time(self) -> float:
        try:
            return float(self.api.simulation.getTime())
        except Exception:  # already dead
            return float("nan")

    def _run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; frees the slots of arrived vehicles.

        The per-sub-step work is kept small (SUMO itself runs slower beside a heavy
        loop): each variable leaves libsumo's dicts in one ``map``/``itemgetter`` pass in
        C straight into the record's dtype, and only the columns in use are cleared.
        Converting each sub-step at once beats collecting the interval's results and
        converting them together: the dicts are still in the caches (measured).
        """
        api = self.api
        slot_of = self._slot_of
        slot_get = slot_of.get
        role_of = self._roles.__getitem__
        read_speed, read_accel, read_lane, read_leader = _READERS
        first, second = itemgetter(0), itemgetter(1)
        min_gap = self._min_gap
        record.clear(record.used)
        no_leader = repeat(-1)
        last = record.speed.shape[0] - 1
        for k in range(last + 1):
            if k == last and self._screenshot is not None:
                api.gui.screenshot(self._screenshot[1], self._screenshot[0])
                self._screenshot = None
            api.simulationStep()
            events = api.simulation.getSubscriptionResults()
            for vehicle in events[VAR_DEPARTED_VEHICLES_IDS]:
                self._admit(vehicle)
            arrived = events[VAR_ARRIVED_VEHICLES_IDS]
            for vehicle in arrived:
                self._leaving.append(slot_of.pop(vehicle))
            record.arrivals[k] = len(arrived)
            collisions = api.simulation.getCollisions()
            if collisions:
                record.collisions[k] = self._count_new_collisions(collisions)
            results = api.vehicle.getAllSubscriptionResults()
            n = len(results)
            if not n:
                continue
            idx = np.fromiter(map(slot_of.__getitem__, results), np.intp, n)
            values = results.values()
            # one C-level pass per variable, straight into the record's dtype
            record.speed[k, idx] = np.fromiter(map(read_speed, values), np.float32, n)
            record.accel[k, idx] = np.fromiter(map(read_accel, values), np.float32, n)
            record.role[k, idx] = np.fromiter(map(role_of, map(read_lane, values)), np.int8, n)
            leaders = list(map(read_leader, values))
            if self.backend != "libsumo":  # TraCI reports None where libsumo reports ("", -1)
                leaders = [leader or NO_LEADER for leader in leaders]
            leader_slot = np.fromiter(map(slot_get, map(first, leaders), no_leader), np.intp, n)
            distance = np.fromiter(map(second, leaders), np.float64, n)
            has_leader = leader_slot >= 0
            followers = idx[has_leader]
            # SUMO's leader distance excludes the follower's own minGap
            record.gap[k, followers] = distance[has_leader] + min_gap[followers]
            record.leader_speed[k, followers] = record.speed[k, leader_slot[has_leader]]
        record.equipped[:] = self._equipped
        record.length[:] = self._length
        record.sigma[:] = self._sigma
        record.serial[:] = self._serial
        record.used = self._used
        self._release()

    def raw_episode(
        self,
        route_file: str | Path,
        seed: int,
        gaps: Sequence[float],
        steps_per_decision: int,
        initial_gap: float,
        *,
        reads: bool = True,
    ) -> float:
        """Wall time (s) of a bare libsumo loop over one episode: the env's floor.

        Starts the same command line, applies the same gaps at the same decisions and
        makes the same SUMO calls the env needs (departure/arrival subscription, one
        subscription per departing vehicle, collisions, all subscription results per
        sub-step), but builds no arrays, measures nothing and keeps no state. Used by
        the benchmarks as the reference the env's overhead is measured against.

        Args:
            reads: ``False`` gives the physical floor instead: only ``simulationStep()``
                and the gap commands, no subscription and no read.
        """
        if self.running:
            raise RuntimeError("raw_episode needs a closed simulation: close() first")
        import libsumo

        if libsumo_simulation() is not None:
            raise SumoError("libsumo runs one simulation per process and another one is open")
        command = self.command(route_file, seed)
        start = time.perf_counter()
        libsumo.start(command)
        try:
            if reads:
                libsumo.simulation.subscribe([VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS])
            gap = initial_gap
            for vtype in self.equipped_types:
                libsumo.vehicletype.setMinGap(vtype, gap)
            for commanded in gaps:
                if commanded != gap:
                    gap = commanded
                    for vtype in self.equipped_types:
                        libsumo.vehicletype.setMinGap(vtype, gap)
                for _ in range(steps_per_decision):
                    libsumo.simulationStep()
                    if not reads:
                        continue
                    events = libsumo.simulation.getSubscriptionResults()
                    for vehicle in events[VAR_DEPARTED_VEHICLES_IDS]:
                        libsumo.vehicle.subscribe(
                            vehicle, VEHICLE_VARIABLES, 0.0, 2.0**31, {VAR_LEADER: self.leader_lookahead}
                        )
                        libsumo.vehicle.getTypeID(vehicle)
                    libsumo.simulation.getCollisions()
                    libsumo.vehicle.getAllSubscriptionResults()
            return time.perf_counter() - start
        finally:
            libsumo.close()

    def statistic(self, name: str) -> int:
        """One of SUMO's running totals of this episode, e.g. ``"teleports.total"`` or ``"vehicles.waiting"``.

        SUMO's ``stats.*`` simulation parameters (``vehicles.loaded``, ``vehicles.inserted``,
        ``vehicles.running``, ``vehicles.waiting`` (the insertion backlog),
        ``teleports.total``, ``teleports.jam``, ``teleports.yield``, ...); an unknown name
        raises SUMO's error.
        """
        return int(float(self.api.simulation.getParameter("", f"stats.{name}")))

    def vehicle_positions(self, edges: Container[str]) -> list[tuple[str, int, float, float]]:
        """(edge, lane index, position on the lane in m, speed in m/s) of every vehicle on ``edges``.

        Per-vehicle getter calls (slow next to the subscriptions): for diagrams of a
        handful of episodes, not for the hot path. Vehicles inside junctions are on no
        edge of a scenario and are skipped.
        """
        vehicle = self.api.vehicle
        out = []
        for vid in vehicle.getIDList():
            edge = vehicle.getRoadID(vid)
            if edge in edges:
                out.append((edge, vehicle.getLaneIndex(vid), vehicle.getLanePosition(vid), vehicle.getSpeed(vid)))
        return out

    def _release(self) -> None:
        for slot in self._leaving:
            self._serial[slot] = -1
            self._equipped[slot] = False
            self._free.append(slot)
        self._leaving.clear()

    def _count_new_collisions(self, collisions) -> int:
        # --collision.action warn re-reports an overlap every step: count each pair once
        new = 0
        for collision in collisions:
            pair = (collision.collider, collision.victim)
            if pair not in self._collided:
                self._collided.add(pair)
                new += 1
        return new
