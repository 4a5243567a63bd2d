"""Greedy evaluation of a policy on paired traffic seeds.

Run ``i`` of every method uses the same traffic seed, so methods are compared on the
same traffic. Metrics per run: near collisions (flagged vehicle-sub-steps), collisions,
mean speed (m/s), mean |acceleration| (m/s^2), mean |jerk| (m/s^3), and the episode
return of every reward the env's transforms write (``ttc_reward``, ``acc_reward``).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from saint_torchrl.env import GAP_ACTIONS, TTC_ACTIONS

__all__ = ["METRICS", "RandomActions", "base_policy", "evaluate", "run_episode"]

METRICS = ("near_collisions", "collisions", "mean_speed", "mean_abs_accel", "mean_abs_jerk")
_SUMMED = {"near_collisions", "collisions"}
REWARD_AGENTS = ("ttc", "acc")


class RandomActions:
    """Uniform random gap and TTC* per decision, from its own seeded generator."""

    def __init__(self, seed: int = 0):
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.batch_size
        tensordict.set(("acc", "action"), torch.randint(GAP_ACTIONS, shape, generator=self.generator))
        tensordict.set(("ttc", "action"), torch.randint(TTC_ACTIONS, shape, generator=self.generator))
        return tensordict


BASE_TTC_ACTION = 8  # TTC* = 4 s, Zhu's: only reward transforms read it


def base_policy(tensordict: TensorDictBase) -> TensorDictBase:
    """Base has no intelligent ACC; with no equipped vehicle the gap reaches no one.

    It still writes a TTC* (4 s, Zhu's fixed value) so that reward transforms, if any,
    score Base's traffic on the same footing as Zhu's.
    """
    tensordict.set(("acc", "action"), torch.zeros(tensordict.batch_size, dtype=torch.int64))
    tensordict.set(("ttc", "action"), torch.full(tensordict.batch_size, BASE_TTC_ACTION, dtype=torch.int64))
    return tensordict


@torch.no_grad()
def run_episode(env: EnvBase, policy: Callable[[TensorDictBase], TensorDictBase]) -> dict[str, float]:
    """One greedy episode; returns the run's metrics (traffic tensors are not kept)."""
    totals = dict.fromkeys(METRICS, 0.0)
    returns: dict[str, float] = {}
    decisions = 0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        while True:
            td = env.step(policy(td))
            traffic = td.get(("next", "traffic"))
            for key in METRICS:
                totals[key] += float(traffic[key].sum() if key in _SUMMED else traffic[key].mean())
            for agent in REWARD_AGENTS:
                reward = td.get(("next", agent, "reward"), None)
                if reward is not None:
                    returns[f"{agent}_reward"] = returns.get(f"{agent}_reward", 0.0) + float(reward.sum())
            decisions += 1
            if bool(td.get(("next", "done")).any()):
                break
            td = step_mdp(td.exclude(("next", "traffic")), exclude_action=False)
    means = {key: value if key in _SUMMED else value / decisions for key, value in totals.items()}
    return {**means, **returns}


def evaluate(make_env: Callable[[int], EnvBase], policy, seeds: Sequence[int]) -> list[dict[str, float]]:
    """Runs one greedy episode per seed, each in a fresh env from ``make_env(seed)``."""
    results = []
    for seed in seeds:
        env = make_env(seed)
        try:
            results.append({"seed": seed, **run_episode(env, policy)})
        finally:
            env.close()
    return results
