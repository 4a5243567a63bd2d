"""The base every simulation backend subclasses: what it is built with, the SUMO command line, its lifecycle.

:class:`SimulationSettings` is everything a backend's constructor takes, checked once;
:class:`Simulation` turns it into SUMO's command line and runs the lifecycle every backend
shares (start, or reload the running SUMO, or start afresh where the reload fails; close),
through a few hooks each backend fills in for its own SUMO API.
"""

from __future__ import annotations

import dataclasses
import logging
import weakref
from collections.abc import Container, Mapping, Sequence
from pathlib import Path

import numpy as np

from saint_torchrl.environment.sumo.common import (
    MAX_VEHICLES,
    CollisionReport,
    IntervalRecord,
    SumoError,
    VehicleClass,
    VehiclePlacements,
    find_sumo_binary,
)
from saint_torchrl.environment.sumo.display import check_display

__all__ = ["Simulation", "SimulationSettings", "close_libsumo", "libsumo_simulation", "process_simulation"]

logger = logging.getLogger(__name__)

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


@dataclasses.dataclass(frozen=True)
class SimulationSettings:
    """What a simulation backend is built with: the network, its vehicle types and SUMO's options.

    Every backend takes one (``make_simulation`` builds it from keyword arguments); the
    values are checked here, before any SUMO starts.

    Args:
        net_file: the network.
        lane_roles: lane id -> 0 mainline / 1 non-mainline; other lanes are outside.
        vehicle_classes: vehicle type id -> :class:`~saint_torchrl.environment.sumo.common.VehicleClass`.
        gui: run ``sumo-gui`` (backends that support it: TraCI).
        sumo_binary: explicit path of the ``sumo``/``sumo-gui`` executable (the native
            backend only checks it: it is the command line's first word).
        display: the X display ``sumo-gui`` opens (``":N"``, e.g. a
            :class:`~saint_torchrl.environment.sumo.display.VirtualDisplay`'s); None:
            ``$DISPLAY``, and with none there ``start`` fails at once, before SUMO starts.
            The simulation's attribute of the same name may be set before each start.
        step_length: sim step in s.
        max_vehicles: slots; exceeding them raises instead of dropping vehicles.
        leader_lookahead: m, how far ahead SUMO searches each vehicle's leader.
        time_to_teleport: s, SUMO's ``--time-to-teleport`` (-1 disables teleports).
        extra_args: more SUMO command-line options.

    Raises:
        ValueError: ``max_vehicles`` below 1 or ``leader_lookahead`` not positive.

    Examples:
        >>> settings = SimulationSettings("onramp.net.xml", {"main_0": 0}, {}, step_length=0.05)
        >>> settings.max_vehicles, settings.step_length, settings.extra_args
        (512, 0.05, ())
        >>> SimulationSettings("onramp.net.xml", {}, {}, max_vehicles=0)
        Traceback (most recent call last):
        ...
        ValueError: max_vehicles must be >= 1, got 0
    """

    net_file: str | Path
    lane_roles: Mapping[str, int]
    vehicle_classes: Mapping[str, VehicleClass]
    gui: bool = False
    sumo_binary: str | Path | None = None
    display: str | None = None
    step_length: float = 0.1
    max_vehicles: int = MAX_VEHICLES
    leader_lookahead: float = 250.0
    time_to_teleport: float = 300.0
    extra_args: Sequence[str] = ()

    def __post_init__(self):
        if not self.max_vehicles >= 1:
            raise ValueError(f"max_vehicles must be >= 1, got {self.max_vehicles}")
        if not self.leader_lookahead > 0:
            raise ValueError(f"leader_lookahead must be > 0 m, got {self.leader_lookahead}")
        # copies: a caller's later edits of its own mapping never reach a built simulation
        for name, value in (
            ("net_file", str(self.net_file)),
            ("lane_roles", dict(self.lane_roles)),
            ("vehicle_classes", dict(self.vehicle_classes)),
            ("max_vehicles", int(self.max_vehicles)),
            ("leader_lookahead", float(self.leader_lookahead)),
            ("extra_args", tuple(self.extra_args)),
        ):
            object.__setattr__(self, name, value)


class Simulation:
    """What the env needs of a SUMO simulation, whatever drives it; restarted (or reloaded) per episode.

    This base writes the SUMO command line from its :class:`SimulationSettings`, so every
    backend runs the same simulation, and runs the lifecycle (:meth:`start`, :meth:`close`)
    so every backend starts, reloads and fails the same way. A subclass drives one SUMO
    API: it fills in the lifecycle's hooks (:attr:`running`, :meth:`_launch`,
    :meth:`_reload`, :meth:`_shutdown`, :meth:`_begin_episode`) and the interval
    (:meth:`set_equipped_gap`, :meth:`run_interval`, :meth:`statistic`,
    :meth:`vehicle_positions`, :meth:`vehicle_placements`, ...).

    Args:
        settings: the network, its vehicle types and SUMO's options.

    Raises:
        ValueError: ``gui=True`` on a backend without a GUI, or no ``sumo`` executable found.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import make_simulation
        >>> scenario = Scenario.load("onramp")
        >>> sim = make_simulation("libsumo", scenario.net_file, scenario.lane_roles(), {})
        >>> sim.command("episode.rou.xml", seed=7)[3:5]
        ['--route-files', 'episode.rou.xml']
        >>> sim.running, sim.settings.step_length
        (False, 0.1)
    """

    backend: str = ""  # the name make_simulation knows this backend by (an instance may say which it drives)
    supports_gui: bool = False
    # the in-process copy of SUMO this backend holds, one simulation per process
    # (claim_process_simulation); None: it holds none (TraCI's servers are processes of their own)
    library: str | None = None
    display: str | None = None  # the X display sumo-gui opens (None: $DISPLAY), where a backend has a GUI

    def __init__(self, settings: SimulationSettings):
        if not isinstance(settings, SimulationSettings):
            raise TypeError(
                f"a simulation is built from SimulationSettings (or by make_simulation), got {type(settings).__name__}"
            )
        if settings.gui and not self.supports_gui:
            raise ValueError(f"gui=True needs backend='traci' ({self.backend} has no GUI)")
        self.settings = settings
        self.binary = find_sumo_binary("sumo-gui" if settings.gui else "sumo", settings.sumo_binary)
        self.display = settings.display
        # every collision of the episode, once, as SUMO reported it (emptied at start())
        self.collision_log: list[CollisionReport] = []

    # ----------------------------------------------------------------- the settings, as the backends read them
    @property
    def net_file(self) -> str:
        return str(self.settings.net_file)

    @property
    def lane_roles(self) -> Mapping[str, int]:
        return self.settings.lane_roles

    @property
    def vehicle_classes(self) -> Mapping[str, VehicleClass]:
        return self.settings.vehicle_classes

    @property
    def gui(self) -> bool:
        return self.settings.gui

    @property
    def step_length(self) -> float:
        return self.settings.step_length

    @property
    def max_vehicles(self) -> int:
        return self.settings.max_vehicles

    @property
    def leader_lookahead(self) -> float:
        return self.settings.leader_lookahead

    @property
    def time_to_teleport(self) -> float:
        return self.settings.time_to_teleport

    @property
    def extra_args(self) -> tuple[str, ...]:
        return tuple(self.settings.extra_args)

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

    # ----------------------------------------------------------------- the lifecycle, the same on every backend
    def start(self, route_file: str | Path, seed: int) -> None:
        """Starts SUMO on a route file, or reloads the running one (faster than a restart).

        A reload that fails (the previous simulation died) closes it and starts a fresh one.

        Raises:
            DisplayUnavailable: ``gui=True`` with no display (none given, none in
                ``$DISPLAY``), before SUMO starts: sumo-gui would die at once, and TraCI
                would relaunch it for a minute.
            SumoError: SUMO did not start (the message has its command line), or another
                simulation of this process holds this backend's copy of SUMO.
        """
        command = self.command(route_file, seed)
        if self.running:
            try:
                self._reload(command[1:])  # SUMO's load takes the arguments without the executable
            except Exception as error:  # the previous simulation died: start a fresh one
                logger.warning("reloading SUMO failed (%s); starting a new simulation", error)
                self.close()
        if not self.running:
            if self.gui and self.display is None:
                check_display("gui=True", virtual=False)
            if self.library is not None:
                claim_process_simulation(self.library, self)
            try:
                self._launch(command)
            except Exception as error:  # libsumo's or libsumocpp's errors, TraCIException, FatalTraCIError, OSError
                self._release_library()
                raise SumoError(f"SUMO failed to start: {error}\ncommand: {' '.join(command)}") from error
        self.collision_log = []
        self._begin_episode()

    def close(self) -> None:
        """Closes SUMO. Safe to call twice, or before :meth:`start`."""
        if not self.running:
            return
        try:
            self._shutdown()
        except Exception as error:  # a crashed SUMO cannot be closed twice
            logger.debug("ignoring error while closing SUMO: %s", error)
        finally:
            self._release_library()

    def _release_library(self) -> None:
        if self.library is not None:
            release_process_simulation(self.library, self)

    # ----------------------------------------------------------------- the lifecycle's hooks
    @property
    def running(self) -> bool:
        raise NotImplementedError

    def _launch(self, command: list[str]) -> None:
        """Starts a fresh SUMO on ``command``; :attr:`running` is true once it returns, and any error means no SUMO."""
        raise NotImplementedError

    def _reload(self, args: list[str]) -> None:
        """Loads a new episode into the running SUMO: SUMO's ``load`` of ``args`` (the command line less its binary)."""
        raise NotImplementedError

    def _shutdown(self) -> None:
        """Closes the running SUMO; :attr:`running` is false afterwards, even where closing raises."""
        raise NotImplementedError

    def _begin_episode(self) -> None:
        """Readies a started or reloaded SUMO for the episode's first interval (fresh slots, subscriptions)."""

    # ----------------------------------------------------------------- what a backend implements
    @property
    def time(self) -> float:
        """The simulation time in s."""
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
