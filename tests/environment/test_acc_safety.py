"""Equipped vehicles that do not crash: scripted SUMO encounters under each ACC preset.

Each case is one of the crashes seen in full episodes (``docs/acc_collisions.md``), with the
equipped vehicle that crashes beside the default that does not (so each test can fail):
the ``"sumo-default"`` preset behind a leader braking hard, a 1 s secure-gap ratio under a
driver cutting in, and SUMO's own insertion check (a strict xfail until SUMO fixes it).
"""

from __future__ import annotations

import pytest
from conftest import MAPPING, write_plain_xml

from saint_torchrl.environment.actions import MIN_GAP
from saint_torchrl.environment.networks import build_network
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.sumo import IntervalRecord, SimulationSettings, SumoSimulation, VehicleClass
from saint_torchrl.environment.vehicles import ACC_PRESETS, DEFAULT_ACC, LEGACY_ACC, AccVehicle, HumanDriver

STEP = 0.1
ACC_LENGTH, HUMAN_LENGTH = 4.05, 4.45


def routes(path, acc: AccVehicle, vehicles: str, gap: float = MIN_GAP) -> None:
    """A route file with an equipped type ``acc`` (holding ``gap``) and a human type ``human``."""
    attributes = " ".join(f'{k}="{v}"' for k, v in acc.vtype_attributes(HumanDriver(), gap).items())
    human = " ".join(f'{k}="{v}"' for k, v in HumanDriver().vtype_attributes().items())
    path.write_text(
        "<routes>\n"
        f'  <vType id="acc" length="{ACC_LENGTH}" {attributes}/>\n'
        f'  <vType id="human" length="{HUMAN_LENGTH}" minGap="0" {human}/>\n'
        '  <route id="r" edges="up down"/>\n'
        f"{vehicles}"
        "</routes>\n"
    )


def simulation_on(net):
    scenario = Scenario.from_network(net, MAPPING, name="road")
    classes = {"acc": VehicleClass(True, ACC_LENGTH, 0.0), "human": VehicleClass(False, HUMAN_LENGTH, 0.5)}
    return SumoSimulation(SimulationSettings(net, scenario.lane_roles(), classes, step_length=STEP, max_vehicles=8))


@pytest.fixture
def simulation(road_net):
    sim = simulation_on(road_net)
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def two_lane_net(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two-lanes")
    nodes, edges = write_plain_xml(folder, lanes=2)
    return build_network(nodes, edges, name="test-road-2", cache_dir=folder / "cache")


def run(sim, seconds: float, control=lambda t: None) -> None:
    """Advances ``seconds`` one sub-step at a time, calling ``control(time)`` before each."""
    record = IntervalRecord(1, sim.max_vehicles)
    for _ in range(round(seconds / STEP)):
        control(sim.time)
        sim.run_interval(record)


def equipped_collisions(sim) -> list:
    return [c for c in sim.collision_log if c.collider_type == "acc"]


def test_the_presets_are_named_and_the_default_never_exceeds_its_safe_speed():
    assert AccVehicle() == AccVehicle.preset(DEFAULT_ACC)
    assert AccVehicle().collision_avoidance_override == 0.0
    assert ACC_PRESETS[LEGACY_ACC].collision_avoidance_override is None  # SUMO's own 2 m/s
    with pytest.raises(ValueError, match="acc preset must be one of"):
        AccVehicle.preset("no-such-acc")


@pytest.mark.parametrize("preset", sorted(ACC_PRESETS))
def test_a_leader_braking_hard_in_front_of_the_smallest_gap(simulation, tmp_path, preset):
    # A platoon of two at 25 m/s, the equipped follower at the smallest commanded gap
    # (1 m + tau x 25 m/s: 3.5 m at 0.1 s); then the leader brakes at 4.5 m/s^2 down to 5 m/s.
    path = tmp_path / "brake.rou.xml"
    leader_front = 200.0
    held = MIN_GAP + AccVehicle.preset(preset).time_headway * 25.0
    follower_front = leader_front - HUMAN_LENGTH - held
    routes(
        path,
        AccVehicle.preset(preset),
        f'  <vehicle id="leader" type="human" route="r" depart="0" departPos="{leader_front}" departSpeed="25"/>\n'
        f'  <vehicle id="follower" type="acc" route="r" depart="0" departPos="{follower_front}" departSpeed="25"/>\n',
    )
    simulation.start(path, seed=1)
    run(simulation, STEP)
    api = simulation.api
    api.vehicle.setSpeedMode("leader", 0)  # the script drives the leader
    run(simulation, 10.0, lambda t: api.vehicle.setSpeed("leader", 25.0))  # the follower settles
    assert api.vehicle.getLeader("follower", 50.0)[0] == "leader"
    settled = api.vehicle.getLeader("follower", 50.0)[1] + MIN_GAP  # the bumper gap
    assert settled == pytest.approx(held, abs=0.5)
    speed = [25.0]

    def brake(t):
        speed[0] = max(speed[0] - 4.5 * STEP, 5.0)
        api.vehicle.setSpeed("leader", speed[0])

    run(simulation, 8.0, brake)
    crashed = equipped_collisions(simulation)
    if preset == LEGACY_ACC:  # SUMO's 2 m/s override drives the follower into the leader
        assert crashed and crashed[0].victim == "leader"
    else:
        assert not simulation.collision_log
        assert api.vehicle.getLeader("follower", 50.0)[1] + MIN_GAP > 0.5  # it stopped short, by the margin


INSERTION_BUG = pytest.mark.xfail(
    strict=True,
    reason="SUMO's insertion check (MSLane::isInsertionSuccess) tests for an overlap with the follower only when "
    "the gap is below the follower's secure gap, and an ACC's is negative behind a faster vehicle at tau = 0.1 s "
    "(docs/acc_collisions.md): when this passes, SUMO has fixed it",
)


@pytest.mark.parametrize(
    "preset",
    # tau = 0.8 s keeps the secure gap positive here (2.2 s x (30 - 36) m/s + 0.8 s x 30 m/s = 10.8 m)
    [pytest.param(name, marks=INSERTION_BUG) if ACC_PRESETS[name].time_headway < 0.5 else name for name in ACC_PRESETS],
)
def test_no_faster_vehicle_is_inserted_on_top_of_an_equipped_one(simulation, tmp_path, preset):
    # Seen on the on-ramp (80 %, traffic seed 0, t = 45 s, at a constant 1 m gap): after an
    # insertion backlog two vehicles
    # enter the same lane in the same step, an equipped one at 30 m/s and, after it in the
    # departure order, a longer, faster one. SUMO's insertion check asks the equipped
    # follower for its secure gap, speed_gain / space_gain * (v - v_new) + tau * v, which
    # is negative for a faster new vehicle, and lets the overlap through. The same happens
    # behind an equipped vehicle stopped at the lane start (a commanded gap that jumped
    # above its spacing stops it there), which opening the gap gradually avoids.
    path = tmp_path / "insert.rou.xml"
    routes(
        path,
        AccVehicle.preset(preset),
        '  <vehicle id="equipped" type="acc" route="r" depart="0" departPos="base" departSpeed="30"/>\n'
        '  <vehicle id="faster" type="human" route="r" depart="0" departPos="base" departSpeed="36"/>\n',
    )
    simulation.start(path, seed=1)
    run(simulation, 5.0)
    assert not simulation.collision_log


# The 1 s ratio of speed gain to space gain that was tried (it narrows the insertion gap of
# the next test but lets drivers cut in too close ahead of equipped vehicles).
ONE_SECOND_RATIO = AccVehicle(time_headway=0.1, gap_control_gains=(0.45, 0.45))


@pytest.mark.parametrize(
    "acc",
    [AccVehicle(), AccVehicle.preset("safe-following"), ONE_SECOND_RATIO],
    ids=["default", "safe-following", "1-s-ratio"],
)
def test_no_driver_cuts_in_from_a_standstill_ahead_of_an_equipped_vehicle(two_lane_net, tmp_path, acc):
    # Seen on the on-ramp (40 %, seed 10001, t = 156 s): a driver stopped at the end of the
    # acceleration lane changes into the mainline 38 m ahead of an ACC at 33 m/s, which
    # brakes at 9 m/s^2 and still hits it at 16 m/s. The lane change is allowed when the
    # gap exceeds the equipped follower's secure gap, speed_gain / space_gain * 33 + 3.3 m.
    sim = simulation_on(two_lane_net)
    path = tmp_path / "cut-in.rou.xml"
    routes(
        path,
        acc,
        '  <route id="down" edges="down"/>\n'
        '  <vehicle id="cutter" type="human" route="down" depart="0" departLane="0" departPos="400" departSpeed="0"/>\n'
        '  <vehicle id="equipped" type="acc" route="r" depart="0" departLane="1" departPos="20" departSpeed="33"/>\n',
    )
    try:
        sim.start(path, seed=1)
        api = sim.api
        run(sim, STEP)
        api.vehicle.setLaneChangeMode("equipped", 0)  # it keeps its lane: the driver ahead decides
        api.vehicle.setLaneChangeMode("cutter", 0b10_0000_0000)  # only asked to, and only into a secure gap
        cut_in_at = []

        def wait_and_cut_in(t):
            api.vehicle.setSpeed("cutter", 0.0)
            # the road is straight along x: the bumper gap from the front positions
            gap = api.vehicle.getPosition("cutter")[0] - HUMAN_LENGTH - api.vehicle.getPosition("equipped")[0]
            if gap < 50 and api.vehicle.getLaneIndex("cutter") == 0:
                api.vehicle.changeLane("cutter", 1, 1.0)  # granted only if the gap is secure
            elif api.vehicle.getLaneIndex("cutter") == 1 and not cut_in_at:
                cut_in_at.append(gap)

        run(sim, 25.0, wait_and_cut_in)
        crashed = equipped_collisions(sim)
        if acc == ONE_SECOND_RATIO:  # the cut-in is granted 37-50 m ahead, and the ACC cannot stop
            assert crashed and crashed[0].victim == "cutter"
        else:  # the driver waits until the equipped vehicle has passed, then changes behind it
            assert not sim.collision_log
            assert cut_in_at and cut_in_at[0] < 0
    finally:
        sim.close()


@pytest.mark.parametrize("rise", [1.0, 5.0])
def test_a_commanded_gap_rising_past_the_spacing_brakes_at_the_emergency_deceleration(simulation, tmp_path, rise):
    # The mechanism behind the crashes left with the default (docs/acc_collisions.md): SUMO
    # computes the ACC's safe speed from the spacing less minGap, so a commanded gap that
    # jumps past the spacing brakes the ACC at emergencyDecel (9 m/s^2), which the human
    # behind it may not survive. A 1 m step (the proposed opening rate, 1 m/s at one
    # decision a second) costs a moment of moderate braking at 25 m/s. With tau = 0.1 s
    # ("safe-following"): at the default 0.8 s the spacing at 25 m/s (21 m) stays above a
    # 6 m minGap, so the jump no longer brakes at all at speed (only in queues, where tau v is small).
    path = tmp_path / "rise.rou.xml"
    routes(
        path,
        AccVehicle.preset("safe-following"),
        '  <vehicle id="leader" type="human" route="r" depart="0" departPos="200" departSpeed="25"/>\n'
        '  <vehicle id="follower" type="acc" route="r" depart="0" departPos="192" departSpeed="25"/>\n',
    )
    simulation.start(path, seed=1)
    run(simulation, STEP)
    api = simulation.api
    api.vehicle.setSpeedMode("leader", 0)
    run(simulation, 20.0, lambda t: api.vehicle.setSpeed("leader", 25.0))  # a steady pair at 25 m/s
    simulation.set_equipped_gap(MIN_GAP + rise)
    accel = []
    run(
        simulation,
        3.0,
        lambda t: (api.vehicle.setSpeed("leader", 25.0), accel.append(api.vehicle.getAcceleration("follower"))),
    )
    decel, emergency = HumanDriver().decel, HumanDriver().emergency_decel
    if rise == 1.0:
        assert min(accel) > -decel / 2
    else:
        assert sum(a <= -emergency + 0.01 for a in accel) >= 5  # half a second at 9 m/s^2
    assert not simulation.collision_log
