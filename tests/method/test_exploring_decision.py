"""The fused exploring decision against the composable policy it replaces in DQN collection."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import Categorical
from torchrl.envs.utils import ExplorationType, set_exploration_type

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.traffic import with_threshold
from saint_torchrl.method.agents import ExponentialEGreedy, make_hierarchical_policy, make_q_network
from saint_torchrl.method.exploring_decision import ExploringDecision
from saint_torchrl.method.ppo import make_ppo_agents
from saint_torchrl.method.training import make_agents, make_env

OUT_KEYS = [("ttc", "action"), ("ttc", "threshold"), ("acc", "observation"), ("acc", "action")]


def composable(agents, ttc_period: int = 1):
    """The exploring policy as TorchRL's modules compose it, over the same learners."""
    acc = agents["acc"]
    if "ttc" not in agents:
        threshold = float(agents.greedy_policy.constant.threshold)
        return make_hierarchical_policy(acc.actor, constant_threshold=threshold, acc_explore=acc.explore)
    ttc = agents["ttc"]
    return make_hierarchical_policy(
        acc.actor, ttc.actor, acc_explore=acc.explore, ttc_explore=ttc.explore, ttc_period=ttc_period
    )


def observations(batch: tuple[int, ...], seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    thresholds = torch.randint(0, TTC_ACTIONS, (*batch, 1), generator=generator) * 0.5  # TTC* in force
    observation = with_threshold(torch.rand(*batch, 13, generator=generator), thresholds)
    steps = torch.arange(max(1, int(torch.tensor(batch).prod()))).reshape(*batch, 1)
    return TensorDict({"observation": observation, "step_count": steps}, list(batch))


@pytest.mark.parametrize(("method", "ttc_period"), [("saint", 1), ("saint", 3), ("zhu", 1), ("ablation_trained", 1)])
@pytest.mark.parametrize("batch", [(), (9,)])
@pytest.mark.parametrize("eps", [1.0, 0.4, 0.0])
def test_same_decision_and_draws_as_the_composable_policy(method, ttc_period, batch, eps):
    torch.manual_seed(0)
    agents = make_agents(method, ttc_period=ttc_period)
    assert isinstance(agents.policy, ExploringDecision)
    for learner in agents.values():
        learner.explore.eps.fill_(eps)
    reference = composable(agents, ttc_period)
    data = observations(batch)
    for mode in (ExplorationType.RANDOM, ExplorationType.DETERMINISTIC):
        with set_exploration_type(mode), torch.no_grad():
            torch.manual_seed(1)
            expected = reference(data.clone())
            after_reference = torch.get_rng_state()
            torch.manual_seed(1)
            fused = agents.policy(data.clone())
            assert torch.equal(torch.get_rng_state(), after_reference)  # the same draws, in number and order
        for key in OUT_KEYS:
            assert fused[key].dtype == expected[key].dtype, key
            assert torch.equal(fused[key], expected[key]), key


def test_it_explores_at_the_modules_epsilon():
    torch.manual_seed(0)
    agents = make_agents("zhu")
    data = observations((4000,))
    agents["acc"].explore.eps.fill_(0.0)
    with set_exploration_type(ExplorationType.RANDOM):
        greedy = agents.policy(data.clone())["acc", "action"]
    agents["acc"].explore.eps.fill_(0.5)  # the training loop decays this buffer in place
    with set_exploration_type(ExplorationType.RANDOM):
        explored = agents.policy(data.clone())["acc", "action"]
    changed = (explored != greedy).float().mean().item()
    assert 0.5 * (1 - 1 / GAP_ACTIONS) - 0.03 < changed < 0.5 * (1 - 1 / GAP_ACTIONS) + 0.03


def test_a_collector_gathers_the_same_batch_from_sumo():
    def collect(fused: bool):
        torch.manual_seed(4)
        agents = make_agents("saint")
        for learner in agents.values():
            learner.explore.eps.fill_(0.5)
        policy = agents.policy if fused else composable(agents)
        env = make_env("saint", seed=6, episode_length=20.0, max_vehicles=300)
        collector = Collector(env, policy, frames_per_batch=20, total_frames=20, auto_register_policy_transforms=False)
        try:
            return next(iter(collector))
        finally:
            collector.shutdown()
            env.close()

    reference, fused = collect(False), collect(True)
    for key in [*OUT_KEYS, ("next", "observation"), ("next", "acc", "reward"), ("next", "ttc", "reward")]:
        assert torch.equal(fused[key], reference[key]), key
    assert len(set(fused["acc", "action"].tolist())) > 1  # it did explore


def test_ppo_agents_keep_the_composable_policy():
    agents = make_ppo_agents("saint")
    assert not isinstance(agents.policy, ExploringDecision)


def test_bad_arguments_are_refused():
    network = make_q_network(GAP_ACTIONS)
    explore = ExponentialEGreedy(Categorical(GAP_ACTIONS), action_key=("acc", "action"))
    ttc_explore = ExponentialEGreedy(Categorical(TTC_ACTIONS), action_key=("ttc", "action"))
    with pytest.raises(ValueError, match="exactly one of ttc_network and constant_threshold"):
        ExploringDecision(network, explore)
    with pytest.raises(ValueError, match="give ttc_explore with ttc_network"):
        ExploringDecision(network, explore, make_q_network(TTC_ACTIONS))
    with pytest.raises(ValueError, match="give ttc_explore with ttc_network"):
        ExploringDecision(network, explore, ttc_explore=ttc_explore, constant_threshold=4.0)
    masked = Categorical(GAP_ACTIONS, mask=torch.ones(GAP_ACTIONS, dtype=torch.bool))
    with pytest.raises(ValueError, match="acc_explore must explore a scalar Categorical action without a mask"):
        ExploringDecision(network, ExponentialEGreedy(masked, action_key=("acc", "action")), constant_threshold=4.0)
