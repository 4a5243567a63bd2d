"""What one agent of the multi-agent view observes: its vehicle's own state beside the segment's 13 features.

An agent's observation (:data:`AGENT_FEATURES`, then the 13 of :mod:`saint_torchrl.environment.traffic`;
feature 20 is the gap in force for *its own* vehicle during the interval, not a fleet-wide one):

====  =====================================================  ======  ======================
 idx   feature (at the interval's last sub-step)              unit    normalised by
====  =====================================================  ======  ======================
  0    its speed                                              m/s     speed limit
  1    its acceleration (signed)                              m/s^2   max accel (2.6)
  2    bumper gap to its leader (1 without one in range)      m       25 m (capped at 25 m)
  3    its leader's speed (0 without one)                     m/s     speed limit
  4    its time to collision (1 where undefined)              s       10 s (capped at 10 s)
  5    its lane index (SUMO's: 0 is the rightmost lane)       --      1 (raw)
  6    1 on the mainline, 0 on the non-mainline               --      --
  7    signed distance to the merge or diverge (see below)    m       1000 m
8-20   the segment's 13 features (20: *its own* gap)          --      as the segment's
====  =====================================================  ======  ======================

The distance to the merge or diverge is measured along the road: on an on-ramp to the node
where the ramp meets the mainline (the start of the acceleration lane), on an off-ramp to the
node where the ramp leaves it; positive ahead of it, negative past it. On a roundabout every
ring edge ends where an arm meets the ring and every entry road ends at its merge, so it is the
distance to the end of the vehicle's road; on an exit road (past its diverge) it is minus the
distance driven on it. Inside a junction it continues the lane the vehicle came from.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase

from saint_torchrl.environment.actions import MAX_GAP, MAX_TTC_THRESHOLD
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.traffic import OBSERVATION_SIZE

__all__ = ["AGENT_FEATURES", "AGENT_OBSERVATION_SIZE", "DISTANCE_SCALE", "MergeDistance", "own_features"]

AGENT_FEATURES = (
    "speed",
    "accel",
    "gap",
    "leader_speed",
    "time_to_collision",
    "lane",
    "mainline",
    "merge_distance",
)
AGENT_OBSERVATION_SIZE = len(AGENT_FEATURES) + OBSERVATION_SIZE
DISTANCE_SCALE = 1000.0  # m


class MergeDistance:
    """The signed distance (m) from a position on a lane to the scenario's merge or diverge.

    Args:
        scenario: the scenario whose network and kind say where the merge or diverge is.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> distance = MergeDistance(Scenario.load("onramp"))
        >>> round(distance("ramp_0", 60.0), 1)  # 300 m of the 360 m ramp still to drive
        300.0
        >>> distance("main_out_1", 10.0) < 0  # past the merge
        True
    """

    def __init__(self, scenario: Scenario):
        network = scenario.network
        edges = network.edge_nodes
        length = {edge: network.lane_length[network.lanes_of(edge)[0]] for edge in edges}
        offsets: dict[str, float] = {}
        if scenario.kind == "roundabout":
            exits = {exit_edge for _, exit_edge in scenario.arms}
            offsets = {edge: 0.0 if edge in exits else length[edge] for edge in edges}
        else:
            ramp_from, ramp_to = edges[scenario.ramp_edge]
            node = ramp_to if scenario.kind == "onramp" else ramp_from
            upstream = [(node, 0.0)]  # (node, its distance to the merge)
            while upstream:
                at, ahead = upstream.pop()
                for edge, (start, end) in edges.items():
                    if end == at and edge not in offsets:
                        offsets[edge] = ahead + length[edge]
                        upstream.append((start, offsets[edge]))
            downstream = [(node, 0.0)]
            while downstream:
                at, ahead = downstream.pop()
                for edge, (start, end) in edges.items():
                    if start == at and edge not in offsets:
                        offsets[edge] = ahead
                        downstream.append((end, ahead - length[edge]))
            for edge in edges:  # off the road graph's paths through the node: the end of its own road
                offsets.setdefault(edge, length[edge])
        self._lane_offset = {lane: offsets[edge] for lane, edge in network.lane_edge.items()}
        for internal, origin in network.internal_from.items():  # a junction continues the lane it leaves
            if origin in self._lane_offset:
                self._lane_offset[internal] = self._lane_offset[origin] - network.lane_length[origin]

    def __call__(self, lane: str, position: float) -> float:
        """Metres from ``position`` on ``lane`` to the merge or diverge (0 on a lane it does not know)."""
        offset = self._lane_offset.get(lane)
        return 0.0 if offset is None else offset - position


def lane_index(lane: str) -> int:
    """SUMO's lane index from a lane id (``<edge>_<index>``, internal lanes too); 0 for none."""
    _, _, index = lane.rpartition("_")
    return int(index) if index.isdigit() else 0


def own_features(
    traffic: TensorDictBase,
    columns: torch.Tensor,
    lanes: Sequence[tuple[str, float]],
    merge_distance: MergeDistance,
    speed_limit: float,
    max_accel: float,
) -> torch.Tensor:
    """[n, len(AGENT_FEATURES)] float32: the own features of the vehicles in ``traffic`` columns ``columns``.

    Args:
        traffic: one decision's ``traffic`` (speeds 0 and gaps +inf where a vehicle is not measured).
        columns: [n] int64, the vehicles' columns.
        lanes: (lane id, position on it) of each, now.
        merge_distance: the scenario's distance to the merge or diverge.
        speed_limit: m/s, normalises the speeds.
        max_accel: m/s^2, normalises the acceleration.
    """
    last = {key: traffic[key][-1, columns] for key in ("speed", "accel", "gap", "leader_speed", "time_to_collision")}
    place = torch.tensor(
        [(lane_index(lane), merge_distance(lane, position) / DISTANCE_SCALE) for lane, position in lanes],
        dtype=torch.float32,
    ).reshape(-1, 2)
    return torch.stack(
        [
            last["speed"] / speed_limit,
            last["accel"] / max_accel,
            last["gap"].clamp(max=MAX_GAP) / MAX_GAP,
            last["leader_speed"] / speed_limit,
            last["time_to_collision"].clamp(max=MAX_TTC_THRESHOLD) / MAX_TTC_THRESHOLD,
            place[:, 0],
            traffic["mainline"][-1, columns].to(torch.float32),
            place[:, 1],
        ],
        dim=-1,
    )
