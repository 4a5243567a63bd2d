"""The harness's ``episode_cost`` is the cost channel's: the same episode's sum under the training env's transform."""

from __future__ import annotations

from collections import deque

import pytest

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.method.training import make_env
from saint_torchrl.reproduction.evaluation import ConstantActions, play_episode, run_episode


def test_the_episode_cost_is_the_training_envs_episode_cost():
    policy = ConstantActions(gap=2.0, ttc_threshold=4.0)
    settings = dict(scenario="onramp", seed=5, episode_length=150, penetration_rate=0.8)
    env = make_env("saint", keep_traffic=True, **settings)  # SafetyCost + EpisodeCost with CostSettings' defaults
    try:
        ((last, _),) = deque(play_episode(env, policy), maxlen=1)
        expected = float(last["next", "episode_cost"])
    finally:
        env.close()
    bare = SumoHighwayEnv(**settings)  # what a sweep runs: no transforms
    try:
        row = run_episode(bare, policy)
    finally:
        bare.close()
    assert expected > 0  # a close gap at 80 % penetration exposes some vehicles to a TTC under 1.5 s
    assert row["episode_cost"] == pytest.approx(expected, rel=0, abs=1e-9)
