"""The native backend: each decision interval in C++, on SUMO's own C++ library (libsumocpp).

:class:`NativeSimulation` owns a simulation of the eclipse-sumo wheel's ``libsumocpp``
through the compiled module ``saint_torchrl.environment.sumo._native._sumocpp`` (its C++
source and CMake build beside it in ``_native/``, compiled by ``pip install``). One call runs a whole interval: the K
sub-steps, the departures and arrivals, the reads of every vehicle (speed, acceleration,
lane, leader within the lookahead), the collisions, straight into the
:class:`~saint_torchrl.environment.sumo.common.IntervalRecord`'s arrays, with the slots,
serials and gaps of :class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation`,
value for value (``tests/environment/test_native_backend.py`` compares whole episodes).

The Python ``libsumo`` module is statically linked: it and ``libsumocpp`` are separate
copies of SUMO, one simulation each per process, so a native and a libsumo simulation can
run side by side in one process, but not two native ones.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import logging
from collections.abc import Container, Sequence
from pathlib import Path
from types import ModuleType

import numpy as np

from saint_torchrl.environment.sumo.common import (
    CollisionReport,
    IntervalRecord,
    SumoError,
    VehiclePlacements,
)
from saint_torchrl.environment.sumo.simulation import Simulation, SimulationSettings

__all__ = ["BUILD_HINT", "NativeSimulation", "native_built", "native_extension"]

logger = logging.getLogger(__name__)

EXTENSION = "saint_torchrl.environment.sumo._native._sumocpp"
LIBRARY = "native"  # the name this backend's SUMO copy goes by in claim_process_simulation
BUILD_HINT = (
    "it is compiled when the package is installed with a C++ compiler present: "
    "reinstall with `pip install -e .` (or `pip install .`) from the source tree, "
    "or pass backend='libsumo'"
)
_loaded: ModuleType | None = None
_libsumocpp: ctypes.CDLL | None = None  # kept loaded for the extension's lifetime


def native_built() -> bool:
    """Whether the compiled module is installed; cheap: finds the file, loads nothing."""
    try:
        return importlib.util.find_spec(EXTENSION) is not None
    except (ImportError, ValueError):
        return False


def native_extension() -> ModuleType:
    """The compiled module, loaded on first use (loading libsumocpp takes ~0.4 s).

    Loads the runtime environment's ``libsumocpp`` from the eclipse-sumo wheel first (by
    path, wherever pip put it; ``RTLD_LOCAL``, so it never stands in for the Python libsumo
    module's own copy of SUMO), then the module, whose dependency on it that satisfies.

    Raises:
        ValueError: the module is not built, does not load, or was built against another
            SUMO release than the one installed; the message says why and how to rebuild.
    """
    global _loaded, _libsumocpp
    if _loaded is not None:
        return _loaded
    if not native_built():
        raise ValueError(f"backend='native' needs the compiled module {EXTENSION}, which is not built: {BUILD_HINT}")
    try:
        import sumo  # the eclipse-sumo wheel

        library = Path(sumo.SUMO_HOME) / "lib64" / "libsumocpp.so"
        if library.is_file() and _libsumocpp is None:
            _libsumocpp = ctypes.CDLL(str(library), mode=ctypes.RTLD_LOCAL)
        from saint_torchrl.environment.sumo._native import _sumocpp  # pyright: ignore[reportMissingModuleSource]
    except (ImportError, OSError, AttributeError) as error:
        raise ValueError(
            f"backend='native': the compiled module {EXTENSION} does not load ({error}); {BUILD_HINT}"
        ) from error
    installed = importlib.metadata.version("eclipse-sumo")
    if _sumocpp.SUMO_VERSION != installed:
        raise ValueError(
            f"backend='native': {EXTENSION} was built against eclipse-sumo {_sumocpp.SUMO_VERSION}, "
            f"this environment has {installed}; {BUILD_HINT}"
        )
    _loaded = _sumocpp
    return _sumocpp


class NativeSimulation(Simulation):
    """One SUMO simulation run by the compiled interval loop, restarted (or reloaded) per episode.

    The same settings, command line, slots and records as
    :class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation` on libsumo, several
    times faster per interval (no Python per vehicle or sub-step). No GUI and no ``api``:
    everything the env reads comes through :meth:`run_interval`, :meth:`statistic`,
    :meth:`vehicle_positions` and :meth:`vehicle_placements`.

    Args:
        settings: the network, its vehicle types and SUMO's options (``gui`` must be
            ``False``: the GUI runs over TraCI).

    Raises:
        ValueError: the compiled module is not built (see :data:`BUILD_HINT`), or a bad
            setting (as :class:`Simulation`).

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import DEFAULT_BACKEND, IntervalRecord, make_simulation
        >>> scenario = Scenario.load("onramp")
        >>> sim = make_simulation(DEFAULT_BACKEND, scenario.net_file, scenario.lane_roles(), {})
        >>> sim.backend == DEFAULT_BACKEND  # "native" where the compiled module is built
        True
        >>> record = IntervalRecord(10, sim.max_vehicles)
        >>> sim.start(route_file, seed=7)  # doctest: +SKIP
        >>> sim.run_interval(record)  # doctest: +SKIP
        >>> sim.close()
    """

    backend = "native"
    supports_gui = False
    library = LIBRARY

    def __init__(self, settings: SimulationSettings):
        self._running = False
        super().__init__(settings)
        self._native = native_extension()
        classes = [(name, c.equipped, c.length, c.sigma, c.min_gap) for name, c in self.vehicle_classes.items()]
        roles = {lane: int(role) for lane, role in self.lane_roles.items()}
        self._interval = self._native.Interval(self.max_vehicles, self.leader_lookahead, roles, classes)

    # ----------------------------------------------------------------- lifecycle
    @property
    def running(self) -> bool:
        return self._running

    def _launch(self, command: list[str]) -> None:
        self._native.start(command)
        self._running = True

    def _reload(self, args: list[str]) -> None:
        self._native.load(args)

    def _shutdown(self) -> None:
        self._running = False
        self._native.close()

    def _begin_episode(self) -> None:
        # new slots; the route file sets the equipped types' minGap again: forget what was commanded
        self._interval.reset()

    def _check_running(self) -> None:
        if not self._running:
            raise RuntimeError("SUMO is not running: call start() first")

    @property
    def time(self) -> float:
        self._check_running()
        return self._native.time()

    # ----------------------------------------------------------------- control and stepping
    def set_equipped_gap(self, gap: float) -> None:
        """Commands every equipped vehicle, present and future, to hold ``gap`` metres.

        Written as the ``minGap`` of the equipped vehicle types (one call per type), as on
        the Python backends.
        """
        if gap == self._interval.equipped_gap:
            return
        self._check_running()
        try:
            self._interval.set_equipped_gap(gap)
        except Exception as error:  # a dead simulation: closed, as run_interval does
            self.close()
            raise SumoError(f"SUMO failed while setting the gap: {type(error).__name__}: {error}") from error

    def set_vehicle_gaps(self, slots: np.ndarray, gaps: np.ndarray) -> None:
        """Commands the equipped vehicles in record columns ``slots`` to hold ``gaps`` metres each, until they leave.

        Each vehicle's own ``minGap`` where it changes, as on the Python backends.

        Raises:
            ValueError: a slot holds no equipped vehicle that is still in the network.
        """
        self._check_running()
        try:
            self._interval.set_vehicle_gaps(np.asarray(slots).tolist(), np.asarray(gaps, np.float64).tolist())
        except ValueError:  # nanobind's std::invalid_argument: a slot without an equipped vehicle
            raise
        except Exception as error:  # a dead simulation: closed, as run_interval does
            self.close()
            raise SumoError(f"SUMO failed while setting a vehicle's gap: {type(error).__name__}: {error}") from error

    def present_serials(self) -> np.ndarray:
        """[S] int64: the serial of the vehicle in each record column now, -1 where none."""
        return np.asarray(self._interval.present_serials(), np.int64)

    def vehicle_id(self, serial: int) -> str:
        """SUMO's id of the vehicle with episode serial ``serial``."""
        return self._interval.vehicle_id(int(serial))

    def lane_positions(self, slots: Sequence[int]) -> list[tuple[str, float]]:
        """(lane id, position on the lane in m) now of the vehicle in each column of ``slots`` (``("", nan)``: none)."""
        self._check_running()
        return self._interval.lane_positions([int(slot) for slot in slots])

    def run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; frees the slots of arrived vehicles.

        Any failure (SUMO's, or a record of the wrong shape) closes the simulation and is
        raised as :class:`SumoError` with the sim time, as on the Python backends; the next
        :meth:`start` begins a fresh simulation.
        """
        self._check_running()
        time_before = self._native.time()
        logged = len(self.collision_log)
        try:
            self._run_interval(record)
        except SumoError:
            self.close()
            raise
        except Exception as error:  # libsumo's TraCIException, ProcessError, ...
            self.close()
            raise SumoError(
                f"SUMO failed between t={time_before:g} s and the next decision: {type(error).__name__}: {error}"
            ) from error
        finally:  # the collisions first seen in the interval, as SumoSimulation logs them
            reports = self._interval.take_collisions()
            if reports:
                self.collision_log.extend(CollisionReport(*report) for report in reports)
        record.equipped_collisions = self._equipped_colliders(logged)

    def _run_interval(self, record: IntervalRecord) -> None:
        """The interval itself, in C++ (the same seam as ``SumoSimulation._run_interval``)."""
        try:
            record.used = self._interval.run(
                record.speed,
                record.accel,
                record.gap,
                record.leader_speed,
                record.leader_slot,
                record.role,
                record.collisions,
                record.arrivals,
                record.equipped,
                record.length,
                record.sigma,
                record.serial,
                record.used,
            )
        except OverflowError as error:  # the C++ loop found no free slot
            raise SumoError(
                f"more than max_vehicles={self.max_vehicles} vehicles are in the simulation; "
                f"raise max_vehicles (vehicles are never dropped silently)"
            ) from error

    def statistic(self, name: str) -> int:
        """One of SUMO's running totals of this episode, e.g. ``"teleports.total"`` or ``"vehicles.waiting"``.

        SUMO's ``stats.*`` simulation parameters, as
        :meth:`~saint_torchrl.environment.sumo.python_api.SumoSimulation.statistic`; an
        unknown name raises SUMO's error.
        """
        self._check_running()
        return int(float(self._native.parameter("", f"stats.{name}")))

    def vehicle_positions(self, edges: Container[str]) -> list[tuple[str, int, float, float]]:
        """(edge, lane index, position on the lane in m, speed in m/s) of every vehicle on ``edges``.

        In SUMO's vehicle order, as on the Python backends; vehicles inside junctions are
        on no edge of a scenario and are skipped.
        """
        self._check_running()
        return [row for row in self._native.vehicle_positions() if row[0] in edges]

    def vehicle_placements(self) -> VehiclePlacements:
        """Where every vehicle in the network is now (front bumper x, y; heading; length; equipped), for drawing.

        The same values, in the same order, as
        :meth:`~saint_torchrl.environment.sumo.python_api.SumoSimulation.vehicle_placements`,
        read in C++ in one call.
        """
        self._check_running()
        return VehiclePlacements.from_rows(self._native.vehicle_placements(), set(self.equipped_types))
