"""Per-agent rewards: each agent's R_ACC and Zhu reward is the fleet one read on its own vehicle alone."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
from saint_torchrl.method.agent_rewards import AgentACCReward, AgentZhuReward, agent_columns
from saint_torchrl.method.rewards import ACCReward, ZhuReward

K, S = 10, 6
INDEX = torch.tensor([4, -1, 0, 2, -1])  # agent slots -> traffic columns (-1: did not act)
COLLISIONS = torch.tensor([1, 0, 0, 2, 0])


def crafted_traffic(seed: int) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    ttc = torch.rand(K, S, generator=generator) * 8.0
    ttc[torch.rand(K, S, generator=generator) < 0.3] = float("inf")
    speed = torch.rand(K, S, generator=generator) * 30.0
    gap = torch.rand(K, S, generator=generator) * 40.0
    gap[0, 1] = float("inf")
    return TensorDict(
        {
            "time_to_collision": ttc,
            "valid": torch.rand(K, S, generator=generator) < 0.8,
            "speed": speed,
            "gap": gap,
            "jerk": torch.randn(S, generator=generator) * 4.0,
            "jerk_valid": torch.rand(S, generator=generator) < 0.7,
            "equipped": torch.ones(S, dtype=torch.bool),
            "equipped_collisions": torch.zeros(1, dtype=torch.int64),
            "travel_time": torch.tensor([70.0]),
            "congested_travel_time": torch.tensor([83.3]),
            "segment_delay": torch.tensor([30.0]),
            "congested_delay": torch.tensor([38.3]),
            "collisions": torch.zeros(1, dtype=torch.int64),
        },
        batch_size=[],
    )


def only(traffic: TensorDict, column: int, collisions: int) -> TensorDict:
    """The traffic as the fleet reward would see it with ``column``'s vehicle the only one (and the only equipped)."""
    alone = traffic.clone()
    keep = torch.zeros(S, dtype=torch.bool)
    keep[column] = True
    alone["valid"] = traffic["valid"] & keep
    alone["jerk_valid"] = traffic["jerk_valid"] & keep
    alone["equipped"] = keep
    alone["equipped_collisions"] = torch.tensor([collisions])
    return alone


def per_agent(transform, traffic: TensorDict) -> torch.Tensor:
    next_td = TensorDict({"traffic": traffic, "agents": {"traffic_index": INDEX, "collisions": COLLISIONS}}, [])
    return transform._step(TensorDict({}, []), next_td)["agents", "reward"]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("efficiency", ["mainline_speed", "segment_delay"])
def test_agent_acc_reward_is_the_fleet_reward_of_its_vehicle_alone(seed, efficiency):
    traffic = crafted_traffic(seed)
    timing = dict(decision_interval=1.0, accel_bound=2.6)
    rewards = per_agent(AgentACCReward(efficiency=efficiency, ttc_threshold=4.0, **timing), traffic)
    assert rewards.shape == (len(INDEX), 1)
    fleet = ACCReward(efficiency=efficiency, **timing)
    threshold = TensorDict({"ttc": {"threshold": torch.tensor([4.0])}}, [])
    for slot, column in enumerate(INDEX.tolist()):
        if column < 0:
            assert rewards[slot].item() == 0.0
            continue
        expected = fleet.reward(threshold, only(traffic, column, 0))
        torch.testing.assert_close(rewards[slot], expected, msg=f"slot {slot}")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agent_zhu_reward_is_the_fleet_reward_of_its_vehicle_alone(seed):
    traffic = crafted_traffic(seed)
    timing = dict(decision_interval=1.0, accel_bound=2.6)
    rewards = per_agent(AgentZhuReward(**timing), traffic)
    fleet = ZhuReward(**timing)
    for slot, column in enumerate(INDEX.tolist()):
        if column < 0:
            assert rewards[slot].item() == 0.0
            continue
        expected = fleet.reward(TensorDict({}, []), only(traffic, column, int(COLLISIONS[slot])))
        torch.testing.assert_close(rewards[slot], expected, msg=f"slot {slot}")


def test_agent_columns_gathers_per_slot_and_per_step():
    values = torch.arange(2 * 3 * 4).reshape(2, 3, 4)  # [batch, K, S]
    index = torch.tensor([[3, 0], [1, -1]])
    assert agent_columns(values, index)[1, 2].tolist() == [values[1, 2, 1].item(), values[1, 2, 0].item()]
    assert agent_columns(values[:, 0], index).tolist() == [[3, 0], [13, 12]]


def test_bad_reward_keys_and_a_missing_threshold_are_named():
    with pytest.raises(ValueError, match=r"reward_key must be \('agents', name\)"):
        AgentACCReward(reward_key="reward")
    with pytest.raises(ValueError, match=r"pass ttc_threshold"):
        per_agent(AgentACCReward(decision_interval=1.0, accel_bound=2.6), crafted_traffic(0))


@pytest.mark.parametrize("reward", [AgentACCReward, AgentZhuReward])
def test_on_the_env_only_acting_agents_are_rewarded(reward):
    env = TransformedEnv(
        MultiAgentHighwayEnv("onramp", max_agents=40, penetration_rate=0.4, seed=3, episode_length=40.0), reward()
    )
    try:
        check_env_specs(env, seed=0)
        td, rewarded = env.reset(), 0
        for _ in range(40):
            td = env.step(td.set(("agents", "action"), torch.full((40,), 9)))
            nxt = td["next", "agents"]
            assert (nxt["reward"][nxt["traffic_index"] < 0] == 0).all()
            rewarded += int((nxt["reward"] != 0).sum())
            if bool(td["next", "done"]):
                break
            td = step_mdp(td, exclude_action=False)
        assert rewarded > 50
    finally:
        env.close()
