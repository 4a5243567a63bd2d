"""The simulator boundary: the only package that talks to SUMO (libsumo, TraCI, the native extension).

A backend is a :class:`~saint_torchrl.environment.sumo.common.Simulation` subclass that
fills an :class:`IntervalRecord` per decision interval. :func:`make_simulation` resolves a
backend name (or takes a class) in this one place:

- ``"libsumo"``: SUMO in-process through libsumo's Python module
  (:class:`~saint_torchrl.environment.sumo.python_api.SumoSimulation`);
- ``"traci"``: SUMO over a socket (several per process, and ``sumo-gui``).

Examples:
    >>> from saint_torchrl.environment.sumo import SIMULATION_BACKENDS, simulation_class
    >>> "libsumo" in SIMULATION_BACKENDS and "traci" in SIMULATION_BACKENDS
    True
    >>> simulation_class("traci").__name__
    'SumoSimulation'
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from saint_torchrl.environment.sumo.common import (
    EQUIPPED_COLOR,
    MAX_VEHICLES,
    IntervalRecord,
    Simulation,
    SumoError,
    VehicleClass,
    close_libsumo,
    find_sumo_binary,
    libsumo_simulation,
)
from saint_torchrl.environment.sumo.python_api import PYTHON_BACKENDS, SumoSimulation

__all__ = [
    "DEFAULT_BACKEND",
    "EQUIPPED_COLOR",
    "MAX_VEHICLES",
    "SIMULATION_BACKENDS",
    "IntervalRecord",
    "Simulation",
    "SumoError",
    "SumoSimulation",
    "VehicleClass",
    "close_libsumo",
    "find_sumo_binary",
    "libsumo_simulation",
    "make_simulation",
    "simulation_class",
]

# The names a simulation backend goes by.
SIMULATION_BACKENDS: tuple[str, ...] = PYTHON_BACKENDS
DEFAULT_BACKEND = "libsumo"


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
    raise ValueError(f"backend must be one of {SIMULATION_BACKENDS} or a Simulation subclass, got {backend!r}")


def make_simulation(
    backend: str | type[Simulation],
    net_file: str | Path,
    lane_roles: Mapping[str, int],
    vehicle_classes: Mapping[str, VehicleClass],
    **options: Any,
) -> Simulation:
    """Builds the simulation of ``backend`` (a name or a :class:`Simulation` subclass); starts no SUMO.

    ``options`` are :class:`Simulation`'s keyword arguments (``gui``, ``step_length``, ...). A
    :class:`SumoSimulation` subclass given as a class runs on libsumo (on TraCI with ``gui=True``).
    """
    cls = simulation_class(backend)
    if issubclass(cls, SumoSimulation):  # one class drives both Python APIs: tell it which
        name = backend if isinstance(backend, str) else "traci" if options.get("gui") else DEFAULT_BACKEND
        options = {**options, "backend": name}
    return cls(net_file, lane_roles, vehicle_classes, **options)
