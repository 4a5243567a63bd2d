"""The simulator boundary: the only package that talks to SUMO (libsumo, TraCI, the native extension).

A backend is a :class:`~saint_torchrl.environment.sumo.simulation.Simulation` subclass,
built from a :class:`~saint_torchrl.environment.sumo.simulation.SimulationSettings`, that
fills an :class:`IntervalRecord` per decision interval. :func:`make_simulation` resolves a
backend name (or takes a class) in this one place:

- ``"native"``: each decision interval in C++ on SUMO's C++ library
  (:class:`~saint_torchrl.environment.sumo.native.NativeSimulation`; the compiled module is
  built by ``pip install`` where a C++ compiler is present); the default where it is built;
- ``"libsumo"``: SUMO in-process through libsumo's Python module
  (:class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation`), the same answers
  bit for bit; the default where the native module is not built (logged once);
- ``"traci"``: SUMO over a socket (several per process, and ``sumo-gui``).

Examples:
    >>> from saint_torchrl.environment.sumo import SIMULATION_BACKENDS, simulation_class
    >>> "libsumo" in SIMULATION_BACKENDS and "traci" in SIMULATION_BACKENDS
    True
    >>> simulation_class("traci").__name__, simulation_class("native").__name__
    ('SumoSimulation', 'NativeSimulation')
    >>> DEFAULT_BACKEND in ("native", "libsumo")
    True
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from saint_torchrl.environment.sumo.common import (
    EQUIPPED_COLOR,
    MAX_VEHICLES,
    CollisionReport,
    IntervalRecord,
    SumoError,
    VehicleClass,
    VehiclePlacements,
    find_sumo_binary,
)
from saint_torchrl.environment.sumo.native import BUILD_HINT, NativeSimulation, native_built
from saint_torchrl.environment.sumo.python_api import PYTHON_BACKENDS, SumoSimulation
from saint_torchrl.environment.sumo.simulation import (
    Simulation,
    SimulationSettings,
    close_libsumo,
    libsumo_simulation,
    process_simulation,
)

__all__ = [
    "DEFAULT_BACKEND",
    "EQUIPPED_COLOR",
    "MAX_VEHICLES",
    "SIMULATION_BACKENDS",
    "CollisionReport",
    "IntervalRecord",
    "NativeSimulation",
    "Simulation",
    "SimulationSettings",
    "SumoError",
    "SumoSimulation",
    "VehicleClass",
    "VehiclePlacements",
    "close_libsumo",
    "find_sumo_binary",
    "free_backend",
    "libsumo_simulation",
    "make_simulation",
    "simulation_class",
]

logger = logging.getLogger(__name__)

# The names a simulation backend goes by.
SIMULATION_BACKENDS: tuple[str, ...] = (NativeSimulation.backend, *PYTHON_BACKENDS)
# The native backend where its compiled module is installed (found, not loaded: loading
# libsumocpp costs ~0.4 s, paid by the first native simulation), else libsumo.
DEFAULT_BACKEND = NativeSimulation.backend if native_built() else "libsumo"
if DEFAULT_BACKEND != NativeSimulation.backend:
    logger.info(
        "the native SUMO backend is not built, so the default backend is libsumo (same answers, slower): %s", BUILD_HINT
    )


def free_backend() -> str:
    """:data:`DEFAULT_BACKEND`, or where an open simulation of this process holds its copy of SUMO, the next free one.

    The native and libsumo backends each run one simulation per process (separate copies of
    SUMO, so one of each side by side); TraCI runs any number. A second env in a process
    (Gymnasium's ``check_env`` makes one while the first is open) then runs on the next
    free one, with the same answers: native, libsumo, traci.

    Examples:
        >>> free_backend() in SIMULATION_BACKENDS  # DEFAULT_BACKEND where no simulation of this process is open
        True
    """
    for backend in dict.fromkeys((DEFAULT_BACKEND, "libsumo")):
        if process_simulation(backend) is None:  # the library is named as the backend
            return backend
    return "traci"


def simulation_class(backend: str | type[Simulation]) -> type[Simulation]:
    """The :class:`Simulation` subclass a backend name stands for (a class is returned as it is).

    Raises:
        ValueError: an unknown name, or a class that is not a :class:`Simulation`.
    """
    if isinstance(backend, type):
        if not issubclass(backend, Simulation):
            raise ValueError(f"backend must be one of {SIMULATION_BACKENDS} or a Simulation subclass, got {backend!r}")
        return backend
    if backend in PYTHON_BACKENDS:
        return SumoSimulation
    if backend == NativeSimulation.backend:
        return NativeSimulation
    raise ValueError(f"backend must be one of {SIMULATION_BACKENDS} or a Simulation subclass, got {backend!r}")


def make_simulation(
    backend: str | type[Simulation],
    net_file: str | Path,
    lane_roles: Mapping[str, int],
    vehicle_classes: Mapping[str, VehicleClass],
    **options: Any,
) -> Simulation:
    """Builds the simulation of ``backend`` (a name or a :class:`Simulation` subclass); starts no SUMO.

    ``options`` are :class:`SimulationSettings`'s fields after the first three (``gui``,
    ``step_length``, ...). A :class:`SumoSimulation` subclass given as a class runs on
    libsumo (on TraCI with ``gui=True``).

    Raises:
        ValueError: an unknown backend, bad options, or ``"native"`` where its compiled
            module is not built (the message says how to build it).
    """
    cls = simulation_class(backend)
    settings = SimulationSettings(net_file, lane_roles, vehicle_classes, **options)
    if issubclass(cls, SumoSimulation):  # one class drives both Python APIs: tell it which
        name = backend if isinstance(backend, str) else "traci" if settings.gui else "libsumo"
        return cls(settings, backend=name)
    return cls(settings)
