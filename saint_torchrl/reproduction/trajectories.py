"""Vehicle trajectories along the mainline, for space-time diagrams.

:func:`record_trajectories` runs one greedy episode and reads, after every decision,
each mainline vehicle's distance from the start of the segment, its lane and speed.
It reads SUMO per vehicle through
:meth:`~saint_torchrl.environment.sumo.simulation.Simulation.vehicle_positions` (slow next to
the env's subscriptions): meant for a handful of diagram runs, not for sweeps.
"""

from __future__ import annotations

import numpy as np

from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.reproduction.evaluation import Policy, play_episode

__all__ = ["mainline_offsets", "record_trajectories"]


def mainline_offsets(env: SumoHighwayEnv) -> dict[str, float]:
    """Mainline edge id -> its start's distance (m) from the start of the segment.

    Edges are taken in the scenario's mainline order; a lane id stands for its edge.
    """
    network = env.scenario.network
    offsets: dict[str, float] = {}
    position = 0.0
    for name in env.scenario.mainline:
        edge = network.lane_edge.get(name, name)
        if edge in offsets:
            continue
        offsets[edge] = position
        position += network.lane_length[network.lanes_of(edge)[0]]
    return offsets


def record_trajectories(env: SumoHighwayEnv, policy: Policy) -> dict:
    """One episode; returns arrays ``time`` (s), ``position`` (m), ``speed`` (m/s), ``lane``.

    One sample per mainline vehicle per decision (vehicles inside junctions are skipped).
    ``lane`` counts from the right-most mainline lane (0), so on the acceleration-lane
    edge of the on-ramp the ramp-side lane is -1.
    """
    offsets = mainline_offsets(env)
    network = env.scenario.network
    # the right-most lane of an edge that is mainline (the on-ramp's merge edge has the
    # acceleration lane below it)
    mainline_lanes = set(env.scenario.lanes_by_role()[0])
    first_lane = {
        edge: min(int(lane.rsplit("_", 1)[1]) for lane in network.lanes_of(edge) if lane in mainline_lanes)
        for edge in offsets
    }
    samples: list[tuple[float, float, float, int]] = []
    for _ in play_episode(env, policy):
        now = env.sim_time
        for edge, lane, position, speed in env.simulation.vehicle_positions(offsets):
            samples.append((now, offsets[edge] + position, speed, lane - first_lane[edge]))
    array = np.array(samples, dtype=np.float64).reshape(-1, 4)
    return {"time": array[:, 0], "position": array[:, 1], "speed": array[:, 2], "lane": array[:, 3].astype(int)}
