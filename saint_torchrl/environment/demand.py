"""Traffic demand: how much traffic an episode gets, and its route file.

Every episode gets a fresh route file drawn from the :class:`TrafficDemand` and a seed:
Poisson arrivals per source, uniform vehicle lengths, the equipped share, (off-ramp)
which mainline vehicles exit and (roundabout) which exit each entering vehicle takes. The
vehicles it writes (the human driver, the ACC vehicle, their presets and SUMO types) are
:mod:`saint_torchrl.environment.vehicles`'.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from saint_torchrl.environment.roundabout import check_turning_shares, draw_exits
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.vehicles import (
    ACC_PREFIX,
    HUMAN_PREFIX,
    LENGTH_BINS,
    AccVehicle,
    HumanDriver,
    vehicle_types,
)

__all__ = ["MAX_LANE_FLOW", "TrafficDemand", "write_routes"]

# Above this a lane cannot carry the flow (SUMO's insertion capacity at 0.1 s steps is
# about 2600 veh/h/lane with these drivers); larger values are almost surely unit errors.
MAX_LANE_FLOW = 2600.0


@dataclasses.dataclass(frozen=True)
class TrafficDemand:
    """How much traffic an episode gets, and which share of it is equipped.

    Args:
        mainline_inflow: veh/h per entry lane (paper: 1800).
        merge_inflow: veh/h entering from the on-ramp (on-ramp scenarios; the paper's
            "merging traffic density").
        exit_inflow: veh/h leaving by the off-ramp (off-ramp scenarios; the paper's
            "exiting traffic density"); exiters are drawn from all entry lanes alike.
        penetration_rate: share of vehicles equipped with the intelligent ACC, in [0, 1].
        entry_inflow: veh/h entering at each arm of a roundabout (roundabout scenarios:
            the merging traffic). 400 veh/h per arm is a busy but undersaturated
            single-lane roundabout: each entry then faces ~400 veh/h circulating, and
            the four entries saturate together at ~600 veh/h per arm, when queues
            reach back along the entry roads (Base study, ``docs/roundabout.md``).
        turning_shares: roundabouts: the probability of leaving by the 1st, 2nd, ...
            exit after the entry (with four arms: right, straight on, left; never a
            U-turn). The default sends half straight on and a quarter each way, so a
            vehicle drives half the ring on average.

    Examples:
        >>> from saint_torchrl import Scenario, TrafficDemand
        >>> TrafficDemand(entry_inflow=300.0).validate(Scenario.load("roundabout"))
        >>> TrafficDemand(turning_shares=(0.5, 0.5)).validate(Scenario.load("roundabout"))
        Traceback (most recent call last):
        ...
        ValueError: turning_shares must be 3 shares (right, straight, left) for 4 arms, got (0.5, 0.5)
    """

    mainline_inflow: float = 1800.0
    merge_inflow: float = 1200.0
    exit_inflow: float = 1000.0
    penetration_rate: float = 0.2
    entry_inflow: float = 400.0
    turning_shares: tuple[float, ...] = (0.25, 0.5, 0.25)

    def validate(self, scenario: Scenario) -> None:
        """Raises ``ValueError`` naming the parameter and its allowed range."""
        if not 0.0 <= self.penetration_rate <= 1.0 or math.isnan(self.penetration_rate):
            raise ValueError(f"penetration_rate must be in [0, 1], got {self.penetration_rate}")
        if not 0.0 < self.mainline_inflow <= MAX_LANE_FLOW:
            raise ValueError(f"mainline_inflow must be in (0, {MAX_LANE_FLOW}] veh/h/lane, got {self.mainline_inflow}")
        if not 0.0 <= self.merge_inflow <= MAX_LANE_FLOW:
            raise ValueError(f"merge_inflow must be in [0, {MAX_LANE_FLOW}] veh/h, got {self.merge_inflow}")
        if not 0.0 <= self.entry_inflow <= MAX_LANE_FLOW:  # one lane per entry
            raise ValueError(f"entry_inflow must be in [0, {MAX_LANE_FLOW}] veh/h per entry, got {self.entry_inflow}")
        if scenario.kind == "roundabout":
            check_turning_shares(self.turning_shares, len(scenario.arms))
        total = self.mainline_inflow * scenario.entry_lanes
        if scenario.kind == "offramp" and not 0.0 <= self.exit_inflow <= total:
            raise ValueError(
                f"exit_inflow must be in [0, {total:g}] veh/h (the mainline inflow of "
                f"{scenario.entry_lanes} lanes), got {self.exit_inflow}"
            )


def _arrivals(rate_per_hour: float, horizon: float, rng: np.random.Generator) -> np.ndarray:
    """Poisson arrival times (s) on [0, horizon)."""
    if rate_per_hour <= 0:
        return np.empty(0)
    mean_headway = 3600.0 / rate_per_hour
    count = int(horizon / mean_headway * 1.5) + 20
    times = np.cumsum(rng.exponential(mean_headway, size=count))
    while times[-1] < horizon:  # rare: draw more until the horizon is covered
        times = np.concatenate([times, times[-1] + np.cumsum(rng.exponential(mean_headway, count))])
    return times[times < horizon]


def _roundabout_departures(
    scenario: Scenario, demand: TrafficDemand, horizon: float, rng: np.random.Generator
) -> list[tuple[float, str, str, str, str]]:
    """One Poisson flow per arm, each vehicle's exit drawn from the turning shares."""
    departures = []
    arms = scenario.arms
    for index, (entry, _) in enumerate(arms):
        times = _arrivals(demand.entry_inflow, horizon, rng)
        exits = draw_exits(index, times.size, demand.turning_shares, len(arms), rng)
        departures += [(t, "entry", entry, arms[e][1], "0") for t, e in zip(times, exits)]
    return departures


def write_routes(
    path: str | Path,
    scenario: Scenario,
    demand: TrafficDemand,
    *,
    horizon: float,
    rng: np.random.Generator,
    driver: HumanDriver = HumanDriver(),
    acc_vehicle: AccVehicle = AccVehicle(),
    initial_gap: float = 10.0,
) -> dict[str, int]:
    """Writes one episode's route file and returns vehicle counts by stream.

    Args:
        path: the ``.rou.xml`` to write.
        scenario: where the traffic runs.
        demand: inflows and penetration rate (validated by the caller).
        horizon: seconds of departures to generate (the episode length).
        rng: the episode's generator; the same state gives the same file.
        driver: the non-equipped driver model.
        acc_vehicle: the equipped vehicle model.
        initial_gap: the equipped vehicles' gap before the first decision (m).
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>", *vehicle_types(driver, acc_vehicle, initial_gap)]

    # (depart, stream, origin, destination, departLane)
    departures: list[tuple[float, str, str, str, str]] = []
    if scenario.kind == "roundabout":
        departures += _roundabout_departures(scenario, demand, horizon, rng)
    mainline_lanes = 0 if scenario.kind == "roundabout" else scenario.entry_lanes  # a roundabout's arms are its sources
    for lane in range(mainline_lanes):
        times = _arrivals(demand.mainline_inflow, horizon, rng)
        if scenario.kind == "offramp":
            share = demand.exit_inflow / (demand.mainline_inflow * scenario.entry_lanes)
            exits = rng.random(times.size) < share
        else:
            exits = np.zeros(times.size, bool)
        for t, leaves in zip(times, exits):
            stream = "exit" if leaves else "main"
            destination = scenario.ramp_edge if leaves else scenario.exit_edge
            departures.append((t, stream, scenario.entry_edge, destination, str(lane)))
    if scenario.kind == "onramp":
        for t in _arrivals(demand.merge_inflow, horizon, rng):
            departures.append((t, "merge", scenario.ramp_edge, scenario.exit_edge, "best"))
    departures.sort(key=lambda d: d[0])

    equipped = rng.random(len(departures)) < demand.penetration_rate
    lengths = rng.integers(0, len(LENGTH_BINS), size=len(departures))
    counts = {"main": 0, "merge": 0, "exit": 0, "entry": 0, "equipped": int(equipped.sum())}
    for i, ((t, stream, origin, destination, lane), eq, li) in enumerate(zip(departures, equipped, lengths)):
        counts[stream] += 1
        vtype = f"{ACC_PREFIX if eq else HUMAN_PREFIX}{LENGTH_BINS[li]}"
        lines.append(
            f'  <trip id="{stream}.{i}" type="{vtype}" depart="{t:.2f}" from="{origin}" '
            f'to="{destination}" departLane="{lane}" departSpeed="max" departPos="base"/>'
        )
    lines.append("</routes>")
    Path(path).write_text("\n".join(lines) + "\n")
    return counts
