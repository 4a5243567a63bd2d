"""The benchmarks' reference loop: one episode of bare SUMO, with no env and no backend around it.

The floor an env's overhead is measured against (``benchmarks/env_overhead.py``,
``train_throughput.py``, ``sweep_scaling.py``, ``grid_projection.py``). It is here, in the
package, because the benchmarks import only the installed package and no script imports
another; no backend and no env calls it.

:func:`raw_episode` runs the episode a simulation would run (its command line, its equipped
types, its leader lookahead) in the language of its backend: a Python loop on libsumo for the
Python backends, a C++ loop on libsumocpp (``_native/reference_loop.cpp``, compiled into the
native extension) for the native one, so each backend is compared with a floor in its own
language.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.environment.sumo.common import SumoError
from saint_torchrl.environment.sumo.native import LIBRARY as NATIVE_LIBRARY
from saint_torchrl.environment.sumo.native import NativeSimulation, native_extension
from saint_torchrl.environment.sumo.python_api import (
    VAR_ARRIVED_VEHICLES_IDS,
    VAR_DEPARTED_VEHICLES_IDS,
    VAR_LEADER,
    VEHICLE_VARIABLES,
)
from saint_torchrl.environment.sumo.simulation import Simulation, libsumo_simulation, process_simulation

__all__ = ["raw_episode"]


def raw_episode(
    simulation: Simulation,
    route_file: str | Path,
    seed: int,
    gaps: Sequence[float],
    steps_per_decision: int,
    initial_gap: float,
    *,
    reads: bool = True,
) -> float:
    """Wall time (s) of a bare loop over one episode of ``simulation``'s: the env's floor.

    Starts ``simulation``'s command line for the episode, applies the same gaps at the same
    decisions and makes the same SUMO calls the env needs (departures and arrivals, one
    subscription or type read per departing vehicle, collisions, every vehicle's speed,
    acceleration, lane and leader per sub-step), but builds no arrays, measures nothing and
    keeps no state. On libsumo from Python for the Python backends; in C++ on libsumocpp
    for the native one (its reads are the interval loop's getters).

    Args:
        simulation: the backend whose episode is run; closed (the loop starts its own SUMO
            in the same copy of SUMO).
        route_file: the episode's routes (``SumoHighwayEnv.episode_inputs``).
        seed: SUMO's seed.
        gaps: the equipped vehicles' gap at each decision, m.
        steps_per_decision: sub-steps per decision.
        initial_gap: m, the gap before the first decision.
        reads: ``False`` gives the physical floor instead: only the sub-steps and the gap
            commands, no subscription and no read.

    Raises:
        RuntimeError: ``simulation`` is running.
        SumoError: another simulation of this process holds that copy of SUMO.

    Examples:
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = SumoHighwayEnv("onramp", seed=0, episode_length=3.0)
        >>> route_file, sumo_seed = env.episode_inputs()
        >>> seconds = raw_episode(env.simulation, route_file, sumo_seed, [11.0] * 3, env.steps_per_decision, 11.0)
        >>> seconds > 0
        True
        >>> env.close()
    """
    if simulation.running:
        raise RuntimeError("raw_episode needs a closed simulation: close() first")
    command = simulation.command(route_file, seed)
    gaps = [float(gap) for gap in gaps]
    if isinstance(simulation, NativeSimulation):
        if process_simulation(NATIVE_LIBRARY) is not None:
            raise SumoError("the native backend runs one simulation per process and another one is open")
        return native_extension().raw_episode(
            command,
            gaps,
            int(steps_per_decision),
            float(initial_gap),
            simulation.equipped_types,
            reads,
            simulation.leader_lookahead,
        )
    return _libsumo_episode(simulation, command, gaps, int(steps_per_decision), float(initial_gap), reads)


def _libsumo_episode(
    simulation: Simulation,
    command: list[str],
    gaps: list[float],
    steps_per_decision: int,
    initial_gap: float,
    reads: bool,
) -> float:
    import libsumo

    if libsumo_simulation() is not None:
        raise SumoError("libsumo runs one simulation per process and another one is open")
    equipped_types, leader_lookahead = simulation.equipped_types, simulation.leader_lookahead
    start = time.perf_counter()
    libsumo.start(command)
    try:
        if reads:
            libsumo.simulation.subscribe([VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS])
        gap = initial_gap
        for vtype in equipped_types:
            libsumo.vehicletype.setMinGap(vtype, gap)
        for commanded in gaps:
            if commanded != gap:
                gap = commanded
                for vtype in equipped_types:
                    libsumo.vehicletype.setMinGap(vtype, gap)
            for _ in range(steps_per_decision):
                libsumo.simulationStep()
                if not reads:
                    continue
                events = libsumo.simulation.getSubscriptionResults()
                for vehicle in events[VAR_DEPARTED_VEHICLES_IDS]:
                    libsumo.vehicle.subscribe(vehicle, VEHICLE_VARIABLES, 0.0, 2.0**31, {VAR_LEADER: leader_lookahead})
                    libsumo.vehicle.getTypeID(vehicle)
                libsumo.simulation.getCollisions()
                libsumo.vehicle.getAllSubscriptionResults()
        return time.perf_counter() - start
    finally:
        libsumo.close()
