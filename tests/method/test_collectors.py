"""TorchRL's standard patterns over the env: ParallelEnv under a Collector, real worker processes."""

from __future__ import annotations

import functools

import pytest
import torch
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import Compose, ParallelEnv, TransformedEnv
from torchrl.envs.utils import RandomPolicy

from saint_torchrl import ACCReward, SumoHighwayEnv, TTCReward, ZhuReward

REWARDS = {"saint": lambda: Compose(TTCReward(), ACCReward()), "zhu": lambda: Compose(ZhuReward())}


def leaf_names_below_the_root(spec) -> set[str]:
    return {key[-1] for key in spec.keys(include_nested=True, leaves_only=True) if isinstance(key, tuple)}


def test_no_traffic_key_is_named_like_a_root_group():
    """tensordict's ``_apply_nest`` looks a missing nested key up in the parent level (design.md):
    a traffic leaf named like a root-level group (``ttc``, ``acc``) breaks ParallelEnv resets."""
    env = TransformedEnv(SumoHighwayEnv("onramp"), REWARDS["saint"]())
    try:
        specs = [env.full_observation_spec, env.full_action_spec, env.full_reward_spec, env.full_done_spec]
        root_groups = {name for spec in specs for name in spec.keys()}
        nested = set().union(*(leaf_names_below_the_root(spec) for spec in specs))
        assert not nested & root_groups
    finally:
        env.close()


def env_under(placement: str, scenario: str, rewards: str):
    make = functools.partial(SumoHighwayEnv, scenario, episode_length=5.0, max_vehicles=300)
    if placement == "parent":
        return TransformedEnv(ParallelEnv(2, make), REWARDS[rewards]())
    return ParallelEnv(2, functools.partial(_transformed, make, rewards))


def _transformed(make, rewards):
    return TransformedEnv(make(), REWARDS[rewards]())


@pytest.mark.parametrize(
    "scenario, rewards, placement, collector",
    [
        ("onramp", "saint", "parent", "collector"),
        ("offramp", "zhu", "parent", "multisync"),
        ("onramp", "zhu", "workers", "collector"),
        ("offramp", "saint", "workers", "multisync"),
    ],
)
def test_parallel_env_under_a_collector_across_episode_ends(scenario, rewards, placement, collector):
    factory = functools.partial(env_under, placement, scenario, rewards)
    spec_env = factory()
    policy = RandomPolicy(spec_env.full_action_spec)
    spec_env.close(raise_if_closed=False)  # a ParallelEnv that never started
    if collector == "collector":
        env = factory()
        env.set_seed(0)
        runner = Collector(env, policy, frames_per_batch=24, total_frames=48)
    else:
        runner = MultiSyncCollector([factory], policy, frames_per_batch=24, total_frames=48)
    batches = []
    try:
        for data in runner:
            batches.append(data)
    finally:
        runner.shutdown()
    data = torch.cat([batch.reshape(-1) for batch in batches])
    assert data.numel() == 48
    assert int(data["next", "done"].sum()) >= 4  # 5-decision episodes: every worker reset inside the batches
    for agent in ("ttc", "acc") if rewards == "saint" else ("acc",):
        assert torch.isfinite(data["next", agent, "reward"]).all()
