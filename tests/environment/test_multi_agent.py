"""The multi-agent view on real SUMO traffic: slots, masks, per-vehicle gaps, and the fleet gap as its special case."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from saint_torchrl import Scenario, SumoHighwayEnv
from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.agent_features import AGENT_FEATURES
from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv, SharedGap
from saint_torchrl.environment.vehicles import ACC_PREFIX

SETTINGS = dict(penetration_rate=0.4, seed=5, episode_length=60.0)
SPEED = AGENT_FEATURES.index("speed")


def episode(env, policy):
    """Every step's tensordict of one episode, ``policy(td, decision)`` writing the actions."""
    steps, td, decision = [], env.reset(), 0
    while True:
        td = env.step(policy(td, decision))
        steps.append(td)
        if bool(td["next", "done"]):
            return steps
        td = step_mdp(td.exclude(("next", "traffic")), exclude_action=False)
        decision += 1


def cycling_gap(decision: int) -> int:
    return (7 * decision) % GAP_ACTIONS


@pytest.mark.parametrize("max_agents", [3, 256])  # 3: most equipped vehicles unslotted, holding the fleet gap
def test_one_shared_gap_reproduces_the_fleet_env_bit_for_bit(max_agents):
    def fleet_policy(td, decision):
        td.set(("acc", "action"), torch.tensor(cycling_gap(decision)))
        return td.set(("ttc", "action"), torch.tensor(decision % TTC_ACTIONS))

    def shared_policy(td, decision):
        return td.set(("acc", "action"), torch.tensor(cycling_gap(decision)))

    with SumoHighwayEnv("onramp", **SETTINGS) as env:
        fleet = episode(env, fleet_policy)
    base = MultiAgentHighwayEnv("onramp", max_agents=max_agents, fleet_action=True, **SETTINGS)
    shared_env = TransformedEnv(base, SharedGap())
    try:
        shared = episode(shared_env, shared_policy)
    finally:
        shared_env.close()
    assert len(shared) == len(fleet) == 60
    assert int(fleet[-1]["next", "traffic", "vehicles"]) > 40
    if max_agents == 3:
        assert int(shared[-1]["next", "unslotted_total"]) > 5
    for decision, (a, b) in enumerate(zip(shared, fleet)):
        for key, expected in b["next", "traffic"].items():
            torch.testing.assert_close(
                a["next", "traffic", key], expected, rtol=0, atol=0, equal_nan=True, msg=f"{key} at {decision}"
            )


@pytest.fixture(scope="module")
def random_episode():
    """An episode of random per-agent gaps on the on-ramp, with few slots (some vehicles unslotted)."""
    env = MultiAgentHighwayEnv("onramp", max_agents=24, backend="libsumo", **SETTINGS)
    generator = torch.Generator().manual_seed(3)
    names = {}

    def policy(td, decision):
        td.set(("agents", "action"), torch.randint(0, GAP_ACTIONS, (24,), generator=generator))
        for slot in torch.nonzero(td["agents", "mask"]).flatten().tolist():
            serial = int(td["agents", "vehicle"][slot])
            names[serial] = (env.vehicle_name(serial), env.simulation.api.vehicle.getTypeID(env.vehicle_name(serial)))
        return td

    try:
        check_env_specs(env, seed=0)
        yield episode(env, policy), names
    finally:
        env.close()


def test_slots_follow_vehicles_from_entry_to_exit(random_episode):
    steps, names = random_episode
    vehicle = torch.stack([td["next", "agents", "vehicle"] for td in steps])  # [T, N]
    mask = torch.stack([td["next", "agents", "mask"] for td in steps])
    assert mask[5:].any(-1).all(), "an empty road after the first vehicles: pick a busier setting"
    assert bool(mask[:, -1].any()), "the last slot was never used: the slots did not run out"
    first_seen = (vehicle >= 0).float().argmax(0)
    for slot in range(vehicle.shape[1]):
        serials = vehicle[first_seen[slot] :, slot]
        assert (serials == serials[0]).all(), f"slot {slot} was given to another vehicle"
        alive = mask[:, slot].nonzero().flatten()
        if alive.numel():  # alive over one unbroken stretch: never revived
            assert alive[-1] - alive[0] + 1 == alive.numel(), slot
    assert all(name_type[1].startswith(ACC_PREFIX) for name_type in names.values())  # every agent is equipped
    total = torch.stack([td["next", "unslotted_total"] for td in steps])
    assert int(total[-1]) > 0 and (total.diff(dim=0) >= 0).all()


def test_masked_slots_read_done_and_zero_and_agents_read_their_vehicle(random_episode):
    steps, _ = random_episode
    for td in steps:
        nxt = td["next"]
        agents, traffic = nxt["agents"], nxt["traffic"]
        masked = ~agents["mask"]
        assert agents["done"][masked].all() and (agents["observation"][masked] == 0).all()
        assert not agents["done"][agents["mask"]].any() or bool(nxt["truncated"])
        acted = agents["traffic_index"] >= 0
        terminated = agents["terminated"].squeeze(-1)
        assert terminated[acted & masked].all() and not terminated[acted & ~masked].any()  # left: masked, terminated
        columns = agents["traffic_index"][acted]
        assert (traffic["vehicle"][columns] == agents["vehicle"][acted]).all()  # the column holds its vehicle
        present = agents["mask"]
        own_columns = [int((traffic["vehicle"] == serial).nonzero()) for serial in agents["vehicle"][present]]
        speed = traffic["speed"][-1, own_columns] / Scenario.load("onramp").speed_limit
        torch.testing.assert_close(agents["observation"][present, SPEED], speed)


def test_each_vehicle_holds_its_own_gap():
    """Even slots ask for 25 m, odd ones for 1 m: followers keep the gap their own agent chose."""
    env = MultiAgentHighwayEnv("onramp", max_agents=200, penetration_rate=0.5, seed=2, episode_length=120.0)
    wide = torch.arange(200) % 2 == 0
    try:
        steps = episode(env, lambda td, decision: td.set(("agents", "action"), torch.where(wide, GAP_ACTIONS - 1, 0)))
    finally:
        env.close()
    gaps = {True: [], False: []}
    for td in steps[60:]:  # settled
        agents, traffic = td["next", "agents"], td["next", "traffic"]
        for slot in agents["mask"].nonzero().flatten().tolist():
            column = int((traffic["vehicle"] == agents["vehicle"][slot]).nonzero())
            gap, speed = float(traffic["gap"][-1, column]), float(traffic["speed"][-1, column])
            if gap < 100.0 and speed > 10.0:  # following someone, moving
                gaps[bool(wide[slot])].append(gap)
    assert len(gaps[True]) > 30 and len(gaps[False]) > 30
    wide_mean, close_mean = (sum(values) / len(values) for values in (gaps[True], gaps[False]))
    assert wide_mean > close_mean + 10.0, (wide_mean, close_mean)


def test_bad_input_names_the_slot_and_the_range():
    with pytest.raises(ValueError, match=r"max_agents must be an integer >= 1"):
        MultiAgentHighwayEnv("onramp", max_agents=0)
    with pytest.raises(ValueError, match=r"SharedGap needs a MultiAgentHighwayEnv\(fleet_action=True\)"):
        TransformedEnv(MultiAgentHighwayEnv("onramp", max_agents=4), SharedGap())
    env = MultiAgentHighwayEnv("onramp", max_agents=8, penetration_rate=0.6, seed=1, episode_length=20.0)
    try:
        td = env.reset()
        for shape in [(7,), (8, 1)]:
            with pytest.raises(ValueError, match=r"must have shape \[8\] \(one gap index per agent slot\)"):
                env.step(TensorDict({"agents": {"action": torch.zeros(shape, dtype=torch.int64)}}, []))
        while not bool(td["agents", "mask"].any()):  # masked slots: anything goes, it is ignored
            td = step_mdp(env.step(td.set(("agents", "action"), torch.full((8,), 99))), exclude_action=False)
        slot = int(td["agents", "mask"].nonzero()[0])
        bad = torch.zeros(8, dtype=torch.int64)
        bad[slot] = GAP_ACTIONS
        with pytest.raises(ValueError, match=rf"slot {slot} must be a gap index in \[0, 24\]"):
            env.step(td.set(("agents", "action"), bad))
        with pytest.raises(ValueError, match=r"integer gap indices"):
            env.step(td.set(("agents", "action"), torch.zeros(8)))
    finally:
        env.close()
