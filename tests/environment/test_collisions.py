"""Scripted SUMO encounters: a near collision and a real collision, each counted right."""

from __future__ import annotations

import pytest
import torch
from conftest import MAPPING

from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.sumo import IntervalRecord, SimulationSettings, SumoSimulation, VehicleClass
from saint_torchrl.environment.traffic import TrafficMeter

STEP = 0.1


def two_vehicle_routes(path, follower_pos: float, leader_pos: float):
    path.write_text(
        "<routes>\n"
        '  <vType id="probe" length="4.5" minGap="0" accel="2.6" decel="4.5" sigma="0"/>\n'
        '  <route id="r" edges="up down"/>\n'
        f'  <vehicle id="leader" type="probe" route="r" depart="0" departPos="{leader_pos}" departSpeed="10" insertionChecks="none"/>\n'
        f'  <vehicle id="follower" type="probe" route="r" depart="0" departPos="{follower_pos}" departSpeed="10" insertionChecks="none"/>\n'
        "</routes>\n"
    )


@pytest.fixture
def scripted(road_net, tmp_path):
    scenario = Scenario.from_network(road_net, MAPPING, name="road")
    classes = {"probe": VehicleClass(False, 4.5, 0.0)}
    sim = SumoSimulation(SimulationSettings(road_net, scenario.lane_roles(), classes, step_length=STEP, max_vehicles=8))
    meter = TrafficMeter(
        decision_interval=STEP,
        segment_length=scenario.segment_length,
        congested_speed=10.0,
        speed_limit=scenario.speed_limit,
        lane_km=scenario.role_lane_length_km(),
        ramp_length=scenario.ramp_length,
    )
    yield sim, meter, tmp_path / "two.rou.xml"
    sim.close()


def drive(sim, meter, speeds, steps):
    """Runs ``steps`` single-sub-step intervals with forced speeds; returns the traffic tds."""
    record = IntervalRecord(1, sim.max_vehicles)
    out = []
    for _ in range(steps):
        for vehicle, speed in speeds().items():
            sim.api.vehicle.setSpeed(vehicle, speed)
        sim.run_interval(record)
        out.append(meter.measure(record, 4.0, 1.0)[0])
    return torch.stack(out)


def test_near_collision_is_flagged_only_while_closing_in(scripted):
    sim, meter, routes = scripted
    two_vehicle_routes(routes, follower_pos=50.0, leader_pos=60.0)  # bumper gap 10 - 4.5 = 5.5 m
    sim.start(routes, seed=1)
    sim.run_interval(IntervalRecord(1, sim.max_vehicles))  # insert both
    for vehicle in ("leader", "follower"):
        sim.api.vehicle.setSpeedMode(vehicle, 0)  # no safety checks: the script drives
        sim.api.vehicle.setLaneChangeMode(vehicle, 0)
    # closing in at 1 m/s: 5.5 m -> 1.5 m in 4 s, then the follower matches the leader
    closing = drive(sim, meter, lambda: {"leader": 10.0, "follower": 11.0}, 40)
    holding = drive(sim, meter, lambda: {"leader": 10.0, "follower": 10.0}, 30)
    gaps = closing["gap"][closing["valid"] & torch.isfinite(closing["gap"])]
    assert gaps.min().item() == pytest.approx(1.5, abs=0.15)
    # flagged while the gap is below 2.5 m and the follower is faster: ~1 s = ~10 steps
    assert 9 <= int(closing["near_collisions"].sum()) <= 11
    # as close but no longer faster: never flagged (paper, section 3)
    assert int(holding["near_collisions"].sum()) == 0
    assert int(closing["collisions"].sum() + holding["collisions"].sum()) == 0
    # TTC while closing in at 1 m/s equals the gap in metres
    ttc = closing["time_to_collision"][closing["valid"] & torch.isfinite(closing["time_to_collision"])]
    assert ttc.min().item() == pytest.approx(1.5, abs=0.15)


def test_a_real_collision_is_counted_once(scripted):
    sim, meter, routes = scripted
    two_vehicle_routes(routes, follower_pos=40.0, leader_pos=60.0)
    sim.start(routes, seed=1)
    sim.run_interval(IntervalRecord(1, sim.max_vehicles))
    for vehicle in ("leader", "follower"):
        sim.api.vehicle.setSpeedMode(vehicle, 0)
        sim.api.vehicle.setLaneChangeMode(vehicle, 0)
    # 15.5 m at 5 m/s closing: contact after ~3.1 s, then both keep overlapping
    ramming = drive(sim, meter, lambda: {"leader": 10.0, "follower": 15.0}, 35)
    overlapping = drive(sim, meter, lambda: {"leader": 10.0, "follower": 10.0}, 30)
    assert int(ramming["collisions"].sum()) == 1
    assert int(overlapping["collisions"].sum()) == 0  # re-reported by SUMO, not recounted
    assert int(ramming["near_collisions"].sum()) > 0  # it was a near collision first
