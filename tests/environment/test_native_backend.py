"""The native backend (C++ interval loop on libsumocpp) gives the libsumo backend's answers, bit for bit."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest
import torch
from conftest import MAPPING, write_plain_xml

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment import AccVehicle, action_of_gap, sumo
from saint_torchrl.environment.actions import GAP_ACTIONS
from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.sumo import IntervalRecord, SumoError, SumoSimulation, VehicleClass, make_simulation
from saint_torchrl.environment.sumo import native as native_module
from saint_torchrl.environment.sumo.simulation import process_simulation
from saint_torchrl.reproduction.evaluation import play_episode

needs_native = pytest.mark.skipif(
    not native_module.native_built(),
    reason=f"the native SUMO backend is not built ({native_module.BUILD_HINT})",
)
RECORD_FIELDS = ("speed", "accel", "gap", "leader_speed", "leader_slot", "role", "collisions", "arrivals")
STATICS = ("equipped", "length", "sigma", "serial")


def rollout(backend: str, scenario, **settings):
    env = SumoHighwayEnv(scenario, backend=backend, seed=11, **settings)
    try:
        torch.manual_seed(5)  # the same random actions for both
        return env.rollout(10_000), env.simulation
    finally:
        env.close()


def assert_identical(actual, expected, what: str) -> None:
    """The same values (assert_close's message where not), then the same bits: the sign of a zero, NaN's payload."""
    torch.testing.assert_close(actual, expected, rtol=0, atol=0, equal_nan=True, msg=lambda m: f"{what}: {m}")
    same_bits = actual.contiguous().numpy().tobytes() == expected.contiguous().numpy().tobytes()
    assert same_bits, f"{what}: equal values in different bits"


@pytest.fixture(scope="module")
def own_scenario(tmp_path_factory):
    """A bring-your-own network: two lanes, 2 km, a side road merging, built from plain XML here."""
    folder = tmp_path_factory.mktemp("own")
    nodes, edges = write_plain_xml(folder, length=2000.0, lanes=2)
    return Scenario.from_plain_xml(nodes, edges, None, MAPPING, name="own-road")


@needs_native
@pytest.mark.parametrize(
    "scenario, settings, busy",
    [
        ("onramp", dict(penetration_rate=0.4, episode_length=60.0), 40),
        ("offramp", dict(penetration_rate=0.2, episode_length=60.0, decision_interval=2.0), 40),
        ("roundabout", dict(penetration_rate=0.4, episode_length=60.0, entry_inflow=900.0), 10),
        ("own", dict(penetration_rate=0.5, episode_length=60.0), 20),
    ],
)
def test_native_traffic_and_observation_equal_libsumo(scenario, settings, busy, own_scenario):
    scenario = own_scenario if scenario == "own" else scenario
    native, _ = rollout("native", scenario, **settings)
    python, _ = rollout("libsumo", scenario, **settings)
    assert native.shape == python.shape
    assert python["next", "traffic", "vehicles"].max() > busy  # real traffic, not an empty road
    assert_identical(native["next", "observation"], python["next", "observation"], "observation")
    for key, expected in python["next", "traffic"].items():
        actual = native["next", "traffic", key]
        assert actual.dtype == expected.dtype and actual.shape == expected.shape, key
        assert_identical(actual, expected, f"traffic/{key}")


@needs_native
@pytest.mark.parametrize("scenario", ["onramp", "roundabout"])
def test_per_vehicle_gaps_give_libsumos_answers(scenario):
    """The multi-agent view: a random gap per equipped vehicle every decision, the same everything on both backends."""
    runs = []
    for backend in ("native", "libsumo"):
        env = MultiAgentHighwayEnv(
            scenario, backend=backend, max_agents=48, penetration_rate=0.5, seed=4, episode_length=60.0
        )
        generator = torch.Generator().manual_seed(1)

        def policy(td, generator=generator):
            return td.set(("agents", "action"), torch.randint(0, GAP_ACTIONS, (48,), generator=generator))

        try:
            runs.append(torch.stack([td for td, _ in play_episode(env, policy)]))
        finally:
            env.close()
    native, python = runs
    assert int(python["next", "agents", "mask"].sum(-1).max()) > 10  # many vehicles with gaps of their own
    for group in ("traffic", "agents"):
        for key, expected in python["next", group].items():
            assert_identical(native["next", group, key], expected, f"{group}/{key}")
    assert_identical(native["next", "observation"], python["next", "observation"], "observation")


class ClampCount(SumoSimulation):
    """libsumo, counting (at each interval's last sub-step) the followers whose leader's front is in a junction."""

    clamped = 0

    def run_interval(self, record) -> None:
        super().run_interval(record)
        vehicle = self.api.vehicle
        for values in vehicle.getAllSubscriptionResults().values():
            leader, distance = values[0x68]  # VAR_LEADER
            if leader and distance == 0.0 and vehicle.getLaneID(leader).startswith(":"):
                ClampCount.clamped += 1


def hold_gap(gap: float):
    """A policy holding one gap (and TTC* index 0) at every decision."""
    acc, ttc = torch.tensor(action_of_gap(gap)), torch.tensor(0)

    def policy(td):
        td.set(("acc", "action"), acc)
        td.set(("ttc", "action"), ttc)
        return td

    return policy


@needs_native
def test_gaps_behind_a_leader_in_a_junction_equal_libsumo():
    """Where SUMO clamps the leader distance at 0, both backends take the gap from positions, bit for bit."""
    # equipped vehicles holding 11 m queue at the roundabout's entries, their leaders half inside the ring
    # (SUMO's own ACC at a 0.1 s time gap, the first choice: the situation arises a few times a minute)
    acc = AccVehicle.preset("sumo-default")
    settings = dict(penetration_rate=0.4, seed=2, episode_length=60.0, acc_vehicle=acc)
    runs = []
    for backend in (ClampCount, "native"):
        with SumoHighwayEnv("roundabout", backend=backend, **settings) as env:
            runs.append(env.rollout(10_000, policy=hold_gap(11.0)))
    assert ClampCount.clamped > 0, "the situation did not arise: pick another seed"
    python, native = runs
    assert_identical(native["next", "observation"], python["next", "observation"], "observation")
    for key, expected in python["next", "traffic"].items():
        assert_identical(native["next", "traffic", key], expected, f"traffic/{key}")


def test_positions_gap_uses_pythons_hypot():
    """The C++ hypot is math.hypot bit for bit (libm's differs in the last bit of ~0.6 % of inputs)."""
    if not native_module.native_built():
        pytest.skip(f"the native SUMO backend is not built ({native_module.BUILD_HINT})")
    extension = native_module.native_extension()
    rng = np.random.default_rng(0)
    points = rng.uniform(-80.0, 80.0, (20_000, 2)) * 10.0 ** rng.integers(-3, 4, (20_000, 2))
    special = [(0.0, 0.0), (3.0, 4.0), (-0.0, 2.5), (1e-310, 3e-310), (np.inf, np.nan), (np.nan, 1.0)]
    for x, y in [*map(tuple, points), *special]:
        expected, actual = math.hypot(x, y), extension._py_hypot(x, y)
        assert actual == expected or (math.isnan(actual) and math.isnan(expected)), (x, y)


def scripted_routes(path) -> None:
    """Free-flowing traffic of a type the simulation was not told about, equipped vehicles, and a crash.

    ``probe`` is not among the vehicle classes (its length and minGap are read from SUMO);
    ``acc`` is equipped. ``crash_a``/``crash_b`` depart overlapping: a collision SUMO reports
    at every sub-step they overlap, counted once.
    """
    path.write_text(
        "<routes>\n"
        '  <vType id="probe" length="4.5" minGap="2.0" accel="2.6" decel="4.5" sigma="0.5"/>\n'
        '  <vType id="acc" length="5.0" minGap="3.0" accel="2.0" decel="4.0" sigma="0"/>\n'
        '  <route id="r" edges="up down"/>\n'
        '  <route id="s" edges="side down"/>\n'
        '  <flow id="main" type="probe" route="r" begin="0" end="90" vehsPerHour="1500" departSpeed="max" '
        'departLane="random"/>\n'
        '  <flow id="eq" type="acc" route="r" begin="0" end="90" vehsPerHour="600" departSpeed="max" '
        'departLane="random"/>\n'
        '  <flow id="ramp" type="probe" route="s" begin="0" end="90" vehsPerHour="400" departSpeed="max"/>\n'
        '  <vehicle id="crash_a" type="probe" route="r" depart="1" departPos="60" departSpeed="5" departLane="0" '
        'insertionChecks="none"/>\n'
        '  <vehicle id="crash_b" type="probe" route="r" depart="1" departPos="58" departSpeed="5" departLane="0" '
        'insertionChecks="none"/>\n'
        "</routes>\n"
    )


@needs_native
def test_both_backends_side_by_side_fill_equal_records(own_scenario, tmp_path):
    """Interval by interval, in one process at once: slots, serials, gaps, collisions, arrivals, statistics."""
    routes = tmp_path / "scripted.rou.xml"
    scripted_routes(routes)
    classes = {"acc": VehicleClass(True, 5.0, 0.0)}
    options = dict(step_length=0.1, max_vehicles=128)
    sims = [
        make_simulation(backend, own_scenario.net_file, own_scenario.lane_roles(), classes, **options)
        for backend in ("libsumo", "native")
    ]
    records = [IntervalRecord(10, 128) for _ in sims]
    collisions = arrivals = 0
    try:
        for episode in range(2):  # the second one reloads: the slots start again
            for sim in sims:
                sim.start(routes, seed=3 + episode)
            for interval in range(100):
                gap = [None, 4.0, 4.0, 12.5, 1.0][interval % 5]  # none commanded at first: SUMO's minGap
                present = sims[0].present_serials()
                np.testing.assert_array_equal(sims[1].present_serials(), present)
                own = np.flatnonzero((present >= 0) & records[0].equipped)  # equipped vehicles in the network
                for sim, record in zip(sims, records):
                    if gap is not None:
                        sim.set_equipped_gap(gap)
                    if interval % 3 == 2:  # gaps of their own, some equal to the fleet's
                        sim.set_vehicle_gaps(own, 4.0 + (own % 3) * 4.25)
                    sim.run_interval(record)
                python, native = records
                serials = sims[0].present_serials()
                columns = np.flatnonzero(serials >= 0).tolist()  # the vehicles still in the network
                assert sims[1].lane_positions(columns) == sims[0].lane_positions(columns)
                names = [sims[0].vehicle_id(int(v)) for v in serials[columns]]
                assert [sims[1].vehicle_id(int(v)) for v in serials[columns]] == names
                for field in (*RECORD_FIELDS, *STATICS):
                    np.testing.assert_array_equal(getattr(native, field), getattr(python, field), err_msg=field)
                assert native.used == python.used
                collisions += int(python.collisions.sum())
                arrivals += int(python.arrivals.sum())
            for name in ("vehicles.inserted", "vehicles.running", "vehicles.waiting", "teleports.total"):
                assert sims[1].statistic(name) == sims[0].statistic(name), name
            assert records[1].used < sims[1].statistic("vehicles.inserted")  # arrivals' slots were reused
            assert sims[1].collision_log == sims[0].collision_log and sims[0].collision_log
            edges = {"up", "down", "side"}
            assert sims[1].vehicle_positions(edges) == sims[0].vehicle_positions(edges)
            assert sims[1].time == sims[0].time
    finally:
        for sim in sims:
            sim.close()
    assert collisions >= 2 and arrivals > 20  # the crash (counted once per pair) and vehicles leaving


@needs_native
def test_one_native_simulation_per_process(own_scenario, tmp_path):
    routes = tmp_path / "scripted.rou.xml"
    scripted_routes(routes)
    first = make_simulation("native", own_scenario.net_file, own_scenario.lane_roles(), {})
    second = make_simulation("native", own_scenario.net_file, own_scenario.lane_roles(), {})
    beside = make_simulation("libsumo", own_scenario.net_file, own_scenario.lane_roles(), {})
    try:
        first.start(routes, seed=1)
        beside.start(routes, seed=1)  # libsumo is another copy of SUMO: it may run beside
        with pytest.raises(SumoError, match="close_libsumo"):
            second.start(routes, seed=1)
        assert not second.running
        sumo.close_libsumo()  # closes both holders
        assert not first.running and not beside.running
        second.start(routes, seed=1)
        second.run_interval(IntervalRecord(5, second.max_vehicles))
        del second  # dropped without close(): collected, it closes SUMO and frees the process
        gc.collect()
        assert process_simulation("native") is None
        first.start(routes, seed=2)
    finally:
        for sim in (first, beside):
            sim.close()


@needs_native
def test_too_many_vehicles_raise_and_close(own_scenario, tmp_path):
    routes = tmp_path / "scripted.rou.xml"
    scripted_routes(routes)
    sim = make_simulation("native", own_scenario.net_file, own_scenario.lane_roles(), {}, max_vehicles=3)
    try:
        sim.start(routes, seed=1)
        with pytest.raises(SumoError, match="max_vehicles=3"):
            for _ in range(20):
                sim.run_interval(IntervalRecord(10, 3))
        assert not sim.running
        sim.start(routes, seed=1)
        with pytest.raises(SumoError, match=r"\[K, max_vehicles\]"):  # a record of another width
            sim.run_interval(IntervalRecord(10, 4))
        assert not sim.running
    finally:
        sim.close()


def test_native_where_not_built_says_how_to_build(monkeypatch):
    assert sumo.DEFAULT_BACKEND == ("native" if native_module.native_built() else "libsumo")
    monkeypatch.setattr(native_module, "_loaded", None)
    monkeypatch.setattr(native_module, "native_built", lambda: False)
    scenario = Scenario.load("onramp")
    with pytest.raises(ValueError, match=r"backend='native'.*not built.*pip install -e \."):
        make_simulation("native", scenario.net_file, scenario.lane_roles(), {})
    assert sumo.simulation_class("native") is sumo.NativeSimulation
