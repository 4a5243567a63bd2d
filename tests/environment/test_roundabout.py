"""The roundabout scenario: its network, the mainline mapping, its demand and the env on it (real SUMO)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from saint_torchrl import Scenario, SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment.demand import write_routes
from saint_torchrl.environment.scenarios import MAINLINE, NON_MAINLINE, available_scenarios
from saint_torchrl.reproduction import base_policy, play_episode


@pytest.fixture(scope="module")
def roundabout() -> Scenario:
    return Scenario.load("roundabout")


def test_the_network_builds_with_its_geometry(roundabout):
    assert "roundabout" in available_scenarios()
    length = {**roundabout.network.lane_length, **roundabout.network.internal_length}
    mainline, non_mainline = roundabout.lanes_by_role()
    assert sorted(mainline) == ["ring_en_0", "ring_nw_0", "ring_se_0", "ring_ws_0"]  # single-lane ring
    for entry, exit in roundabout.arms:
        assert length[f"{entry}_0"] == pytest.approx(150.0, abs=0.1) == roundabout.ramp_length
        assert length[f"{exit}_0"] == pytest.approx(150.0, abs=0.1)
    # the circulating length: the ring edges plus the through lanes inside the ring junctions
    through = [
        lane
        for lane, origin in roundabout.network.internal_from.items()
        if origin in mainline and length[lane] > 10.0  # the exit turns are the short ones (~8 m)
    ]
    assert len(through) == 4
    circulating = sum(length[lane] for lane in mainline + through)
    assert roundabout.segment_length == pytest.approx(circulating, abs=0.5)
    assert roundabout.congested_speed < roundabout.speed_limit


def test_the_ring_is_the_mainline_and_the_arms_are_not(roundabout):
    roles = roundabout.lane_roles()
    assert set(roles) == set(roundabout.network.lane_length) | set(roundabout.network.internal_length)  # all lanes
    for lane, role in roles.items():
        if lane.startswith("ring_"):
            assert role == MAINLINE, lane
        elif lane.startswith(("in_", "out_")):
            assert role == NON_MAINLINE, lane
    # inside a ring junction: the entry turn is the merging (non-mainline) vehicle's, the rest the ring's
    for internal, origin in roundabout.network.internal_from.items():
        assert roles[internal] == (NON_MAINLINE if origin.startswith("in_") else MAINLINE)


def test_turning_shares_choose_the_exits(roundabout, tmp_path):
    routes = tmp_path / "r.rou.xml"
    demand = TrafficDemand(entry_inflow=600.0, turning_shares=(1.0, 0.0, 0.0), penetration_rate=0.0)
    counts = write_routes(routes, roundabout, demand, horizon=300.0, rng=np.random.default_rng(0))
    trips = re.findall(r'from="(\w+)" to="(\w+)"', routes.read_text())
    assert counts["entry"] == len(trips) > 4 * 30  # ~50 per arm
    arms = roundabout.arms
    right_turn = {arms[i][0]: arms[(i + 1) % len(arms)][1] for i in range(len(arms))}
    assert all(to == right_turn[origin] for origin, to in trips)  # everyone turns right
    assert {origin for origin, _ in trips} == {entry for entry, _ in arms}  # one flow per arm

    default = write_routes(routes, roundabout, TrafficDemand(), horizon=600.0, rng=np.random.default_rng(1))
    trips = re.findall(r'from="(\w+)" to="(\w+)"', routes.read_text())
    entries = [entry for entry, _ in arms]
    offsets = [(([e for _, e in arms].index(to) - entries.index(origin)) % len(arms)) for origin, to in trips]
    shares = np.bincount(offsets, minlength=4) / len(offsets)
    assert shares[0] == 0  # never a U-turn
    assert shares[1:] == pytest.approx(TrafficDemand.turning_shares, abs=0.06)
    assert default["entry"] == pytest.approx(4 * TrafficDemand.entry_inflow / 6, rel=0.15)  # 10 minutes, 4 arms


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"entry_inflow": -1.0}, r"entry_inflow must be in \[0, 2600"),
        ({"entry_inflow": 9000.0}, r"entry_inflow must be in \[0, 2600"),
        ({"turning_shares": (0.5, 0.5)}, r"turning_shares must be 3 shares \(right, straight, left\) for 4 arms"),
        ({"turning_shares": (0.5, 0.7, -0.2)}, r"turning_shares must be numbers in \[0, 1\]"),
        ({"turning_shares": (0.2, 0.2, 0.2)}, r"turning_shares must sum to 1"),
        ({"turning_shares": "right"}, r"turning_shares must be 3 shares"),
    ],
)
def test_bad_roundabout_demand_is_rejected_before_sumo_starts(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SumoHighwayEnv("roundabout", **kwargs)
    from saint_torchrl.environment import sumo

    assert sumo.libsumo_simulation() is None


def test_bad_arms_are_rejected(roundabout):
    net = roundabout.net_file
    mapping = {
        "kind": "roundabout",
        "mainline": list(roundabout.mainline),
        "non_mainline": list(roundabout.non_mainline),
        "entry_edge": "in_e",
        "exit_edge": "out_e",
        "ramp_edge": "in_e",
        "arms": [list(arm) for arm in roundabout.arms],
    }
    assert Scenario.from_network(net, mapping).arms == roundabout.arms
    with pytest.raises(ValueError, match="at least 3 arms"):
        Scenario.from_network(net, {**mapping, "arms": [["in_e", "out_e"], ["in_n", "out_n"]]})
    with pytest.raises(ValueError, match=r"arms name \['in_x'\], which are not edges"):
        Scenario.from_network(net, {**mapping, "arms": [*mapping["arms"][:3], ["in_x", "out_s"]]})
    with pytest.raises(ValueError, match="exit_edge 'in_n' must be one of the arms'"):
        Scenario.from_network(net, {**mapping, "exit_edge": "in_n"})
    with pytest.raises(ValueError, match="an \\[entry, exit\\] pair"):
        Scenario.from_network(net, {**mapping, "arms": [["in_e"], *mapping["arms"][1:]]})
    with pytest.raises(ValueError, match="arms are for roundabouts"):
        Scenario.from_network(net, {**mapping, "kind": "onramp"})


def test_check_env_specs_and_the_features():
    with SumoHighwayEnv("roundabout", seed=0, episode_length=30.0) as env:
        check_env_specs(env)
        td = env.rollout(30)
    observation = td["next", "observation"][-1]
    assert torch.isfinite(observation).all()
    assert observation[6] > 0 and observation[8] > 0  # vehicles in the ring and on the arms
    assert observation[10] == pytest.approx(150.0 / 1000.0)  # the entry road's length


def test_the_same_seed_replays_the_same_episode():
    def episode(seed: int) -> list[torch.Tensor]:
        with SumoHighwayEnv("roundabout", seed=seed, penetration_rate=0.4, episode_length=40.0) as env:
            steps = [td["next"].select("observation", ("traffic", "speed")) for td, _ in play_episode(env, base_policy)]
        return [s["observation"] for s in steps] + [s["traffic", "speed"] for s in steps]

    first, again, other = episode(3), episode(3), episode(4)
    assert all(torch.equal(a, b) for a, b in zip(first, again))
    assert not all(torch.equal(a, b) for a, b in zip(first, other))


def test_base_near_collisions_grow_with_the_entry_flow_without_teleports():
    """Two short Base episodes: light and saturated entries (the full study: studies/roundabout_base.py)."""

    def events(entry_inflow: float) -> tuple[int, int, int]:
        with SumoHighwayEnv("roundabout", penetration_rate=0.0, seed=1000, entry_inflow=entry_inflow,
                            episode_length=120.0) as env:  # fmt: skip
            near = sum(int(td["next", "traffic", "near_collisions"].sum()) for td, _ in play_episode(env, base_policy))
            return near, env.simulation.statistic("teleports.total"), env.simulation.statistic("vehicles.loaded")

    light, heavy = events(200.0), events(800.0)
    assert heavy[0] > 10 * max(light[0], 10)  # flagged vehicle-sub-steps: ~20 vs ~4000
    assert light[1] == heavy[1] == 0  # nobody teleports, not even with saturated entries
    assert heavy[2] > 3 * light[2]
