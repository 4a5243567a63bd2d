"""The libsumo and TraCI backends: SUMO driven from Python.

:class:`SumoSimulation` starts SUMO (libsumo in-process, TraCI over a socket when asked,
``sumo-gui`` through TraCI), subscribes every vehicle once at departure and reads all of
them per sim step from the subscription results into fixed-size arrays
(:class:`~saint_torchrl.environment.sumo.common.IntervalRecord`): no per-vehicle getter
calls on the hot path. Vehicles keep their array slot from departure to the end of the
decision interval in which they arrive, so a slot means one vehicle for a whole interval.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
from collections.abc import Container, Sequence
from itertools import repeat
from operator import itemgetter
from pathlib import Path

import numpy as np

from saint_torchrl.environment.sumo.common import (
    EQUIPPED_COLOR,
    CollisionReport,
    IntervalRecord,
    SumoError,
    VehicleClass,
    VehiclePlacements,
)
from saint_torchrl.environment.sumo.display import display_environment
from saint_torchrl.environment.sumo.simulation import Simulation, SimulationSettings

__all__ = ["PYTHON_BACKENDS", "SumoSimulation"]

logger = logging.getLogger(__name__)

# traci.constants values, fixed by the TraCI protocol (kept here so importing this
# module does not import traci).
VAR_SPEED, VAR_ACCELERATION, VAR_LANE_ID, VAR_LEADER = 0x40, 0x72, 0x51, 0x68
VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS = 0x74, 0x7A
VEHICLE_VARIABLES = (VAR_SPEED, VAR_ACCELERATION, VAR_LANE_ID, VAR_LEADER)
_READERS = tuple(map(itemgetter, VEHICLE_VARIABLES))  # a vehicle's subscription dict -> one variable
PYTHON_BACKENDS = ("libsumo", "traci")  # the SUMO Python APIs this class drives
NO_LEADER = ("", -1.0)  # libsumo reports this; TraCI reports None
_label_counter = itertools.count()


class _LaneRoles(dict):
    """lane id -> role, -1 for any other lane; lookups stay in C for the lanes it holds."""

    def __missing__(self, lane: str) -> int:
        return -1


class SumoSimulation(Simulation):
    """One SUMO simulation driven from Python (libsumo or TraCI), restarted (or reloaded) per episode.

    Args:
        settings: the network, its vehicle types and SUMO's options (``gui=True`` needs
            ``backend="traci"``).
        backend: ``"libsumo"`` (in-process, fast; one simulation per process) or
            ``"traci"`` (socket; several per process, and the GUI).

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import IntervalRecord, SimulationSettings, SumoSimulation
        >>> scenario = Scenario.load("onramp")
        >>> sim = SumoSimulation(SimulationSettings(scenario.net_file, scenario.lane_roles(), {}))
        >>> sim.start(route_file, seed=7)  # doctest: +SKIP
        >>> record = IntervalRecord(10, sim.max_vehicles)
        >>> sim.run_interval(record)  # doctest: +SKIP
        >>> sim.close()
    """

    def __init__(self, settings: SimulationSettings, *, backend: str = "libsumo"):
        if backend not in PYTHON_BACKENDS:
            raise ValueError(f"backend must be one of {PYTHON_BACKENDS}, got {backend!r}")
        self.backend = backend
        self.supports_gui = backend == "traci"
        self.library = "libsumo" if backend == "libsumo" else None  # TraCI's SUMO is a process of its own
        super().__init__(settings)
        self._roles = _LaneRoles(self.lane_roles)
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
        self._own_gap = np.full(self.max_vehicles, np.nan)  # a vehicle's own commanded gap (NaN: its type's)
        self._id_of: list[str | None] = [None] * self.max_vehicles  # slot -> the SUMO id of its vehicle
        self._ids: list[str] = []  # serial -> SUMO id, for the episode

    @property
    def running(self) -> bool:
        return self._api is not None

    def _launch(self, command: list[str]) -> None:
        if self.backend == "libsumo":
            import libsumo

            libsumo.start(command)
            self._api = libsumo
            self._leader_parameter = self.leader_lookahead
        else:
            import traci

            self._traci_label = f"saint-{os.getpid()}-{next(_label_counter)}"
            with display_environment(self.display if self.gui else None):  # sumo-gui inherits it
                traci.start(command, label=self._traci_label)
            self._api = traci.getConnection(self._traci_label)
            self._leader_parameter = ("d", self.leader_lookahead)

    def _reload(self, args: list[str]) -> None:
        self.api.load(args)

    def _shutdown(self) -> None:
        api, self._api = self.api, None
        api.close()

    def _begin_episode(self) -> None:
        self._reset_vehicle_state()
        # the route file sets the equipped types' minGap again: forget what was commanded
        self._equipped_gap = float("nan")
        self.api.simulation.subscribe([VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS])
        if self.gui:  # equipped vehicles stand out (red; the others keep SUMO's yellow)
            for vtype in self.equipped_types:
                self.api.vehicletype.setColor(vtype, EQUIPPED_COLOR)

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
        self._min_gap[self._equipped & np.isnan(self._own_gap)] = gap  # a vehicle's own gap stays

    def set_vehicle_gaps(self, slots: np.ndarray, gaps: np.ndarray) -> None:
        """Commands the equipped vehicles in record columns ``slots`` to hold ``gaps`` metres each, until they leave.

        One ``vehicle.setMinGap`` per vehicle whose gap changes (SUMO copies its type into one of
        its own); a vehicle already holding the gap asked is left alone.

        Raises:
            ValueError: a slot holds no equipped vehicle that is still in the network.
        """
        vehicle = self.api.vehicle
        for slot, gap in zip(np.asarray(slots).tolist(), np.asarray(gaps, np.float64).tolist()):
            own = self._own_gap[slot]
            if gap == own or (own != own and gap == self._equipped_gap):  # already held
                continue
            name = self._id_of[slot]
            if name is None or not self._equipped[slot]:
                raise ValueError(f"slot {slot} holds no equipped vehicle in the network: its gap cannot be set")
            try:
                vehicle.setMinGap(name, gap)
            except Exception as error:  # a dead simulation: closed, as run_interval does
                self.close()
                raise SumoError(f"SUMO failed while setting {name}'s gap: {type(error).__name__}: {error}") from error
            self._own_gap[slot] = gap
            self._min_gap[slot] = gap

    def present_serials(self) -> np.ndarray:
        """[S] int64: the serial of the vehicle in each record column now, -1 where none."""
        return self._serial.copy()

    def vehicle_id(self, serial: int) -> str:
        """SUMO's id of the vehicle with episode serial ``serial``."""
        return self._ids[serial]

    def lane_positions(self, slots: Sequence[int]) -> list[tuple[str, float]]:
        """(lane id, position on the lane in m) now of the vehicle in each column of ``slots`` (``("", nan)``: none)."""
        vehicle = self.api.vehicle
        out = []
        for slot in slots:
            name = self._id_of[slot]
            out.append(("", math.nan) if name is None else (vehicle.getLaneID(name), vehicle.getLanePosition(name)))
        return out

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
        self._id_of[slot] = vehicle
        self._ids.append(vehicle)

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

    def set_gui_view(
        self, *, zoom: float | None = None, offset: tuple[float, float] | None = None, view: str = "View #0"
    ) -> None:
        """Zooms (percent) and centres (network x, y in m) sumo-gui's ``view``.

        Raises:
            ValueError: without ``gui=True``.
        """
        if not self.gui:
            raise ValueError("the view needs sumo-gui: build the simulation with gui=True (backend='traci')")
        if zoom is not None:
            self.api.gui.setZoom(view, zoom)
        if offset is not None:
            self.api.gui.setOffset(view, *offset)

    def run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; frees the slots of arrived vehicles.

        Any failure of SUMO's (a libsumo exception, a lost TraCI connection, a dead
        process) closes the simulation and is raised as :class:`SumoError` with the sim
        time; the next :meth:`start` begins a fresh simulation.
        """
        time_before = self._sim_time
        logged = len(self.collision_log)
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
        record.equipped_collisions = self._equipped_colliders(logged)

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
            record.leader_slot[k, followers] = leader_slot[has_leader]
            clamped = has_leader & (distance == 0.0)
            if clamped.any():  # rare: a leader inside a junction (see _junction_gaps)
                self._junction_gaps(record.gap, k, results, leaders, idx, leader_slot, np.flatnonzero(clamped))
        record.equipped[:] = self._equipped
        record.length[:] = self._length
        record.sigma[:] = self._sigma
        record.serial[:] = self._serial
        record.used = self._used
        self._release()

    def _junction_gaps(self, gap, k, results, leaders, idx, leader_slot, candidates) -> None:
        """Bumper gaps from positions where SUMO clamped the leader distance at 0.

        When a leader's front is on a junction-internal lane, libsumo reports the leader
        distance as 0 however far it is, so distance + minGap would give the follower's
        minGap (an equipped follower 6 m behind such a leader was reported at 11 m). There
        the gap is the straight-line distance between the two front bumpers less the
        leader's length (exact on straight lanes; on a junction's curve it is a little
        short). A distance of exactly 0 to a leader on a normal lane is left as SUMO says.
        """
        ids = list(results)
        vehicle = self.api.vehicle
        for i in candidates:
            follower, leader = ids[i], leaders[i][0]
            if not results[leader][VAR_LANE_ID].startswith(":"):
                continue
            (fx, fy), (lx, ly) = vehicle.getPosition(follower), vehicle.getPosition(leader)
            gap[k, idx[i]] = max(math.hypot(lx - fx, ly - fy) - float(self._length[leader_slot[i]]), 0.0)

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

    def vehicle_placements(self) -> VehiclePlacements:
        """Where every vehicle in the network is now (front bumper x, y; heading; length; equipped), for drawing.

        Per-vehicle getter calls (four per vehicle, ~0.2 ms for a hundred on libsumo; over
        TraCI's socket ~20 times that): once per drawn frame, never on the hot path.
        Vehicles inside junctions are included (a roundabout's ring is mostly junction).
        """
        vehicle = self.api.vehicle
        rows = [
            (vehicle.getTypeID(vid), *vehicle.getPosition(vid), vehicle.getAngle(vid), vehicle.getLength(vid))
            for vid in vehicle.getIDList()
        ]
        return VehiclePlacements.from_rows(rows, set(self.equipped_types))

    def _release(self) -> None:
        for slot in self._leaving:
            self._serial[slot] = -1
            self._equipped[slot] = False
            self._own_gap[slot] = np.nan
            self._id_of[slot] = None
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
                self.collision_log.append(
                    CollisionReport(
                        self._sim_time,
                        collision.collider,
                        collision.victim,
                        collision.colliderType,
                        collision.victimType,
                        float(collision.colliderSpeed),
                        float(collision.victimSpeed),
                        collision.lane,
                        collision.type,
                    )
                )
        return new
