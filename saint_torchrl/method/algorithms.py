"""The training algorithms by name: each one's agent builder and settings, torch-free.

A trained run's config says which algorithm trained it (``"algorithm"``: ``"dqn"``,
``"ppo"``, ``"ppo_lagrangian"``, or ``"ippo"`` / ``"mappo"`` on the multi-agent env);
:func:`agent_builder` is the one place that turns the name into the function that rebuilds
its agents (:meth:`~saint_torchrl.method.policy_file.PolicyFile.build_agents` calls it).
The builders are named here as ``"module:function"`` strings (as Gymnasium's entry points)
and imported on first use: ``ppo`` builds on ``training``, so ``training`` importing
``ppo`` would make a circle, and this module imports neither (the import contract in
``pyproject.toml`` keeps every arrow in the package one way). To add an algorithm, add
its entry to :data:`ALGORITHMS`.

Examples:
    >>> sorted(ALGORITHMS)
    ['dqn', 'ippo', 'mappo', 'ppo', 'ppo_lagrangian']
    >>> ALGORITHMS["ppo"].settings.__name__
    'PPOSettings'
    >>> agent_builder("ppo").__name__
    'make_ppo_agents'
    >>> agent_builder("sac")
    Traceback (most recent call last):
    ...
    ValueError: algorithm must be one of ('dqn', 'ppo', 'ppo_lagrangian', 'ippo', 'mappo'), got 'sac'
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from typing import Any

from saint_torchrl.method.training_configs import AgentSettings, PPOSettings

__all__ = ["ALGORITHMS", "Algorithm", "agent_builder", "algorithm_settings"]


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """Where an algorithm's agents come from.

    Attributes:
        builder: ``"module:function"`` of the function that builds the agents, called as
            ``builder(method, settings, ttc_period=..., zhu_threshold=..., ablation_threshold=...)``
            and each of ``run_settings`` as a keyword.
        settings: the dataclass of its agents' hyperparameters (a run config's ``agent``).
        run_settings: further fields of the run's config the builder takes (the multi-agent
            learners' ``max_agents``: their networks are as wide as the env's group).

    Examples:
        >>> ALGORITHMS["dqn"].builder
        'saint_torchrl.method.training:make_agents'
    """

    builder: str
    settings: type
    run_settings: tuple[str, ...] = ()


ALGORITHMS: dict[str, Algorithm] = {
    "dqn": Algorithm("saint_torchrl.method.training:make_agents", AgentSettings),
    "ppo": Algorithm("saint_torchrl.method.ppo:make_ppo_agents", PPOSettings),
    # PPO's agents with a cost critic each (its multiplier lives in the run's checkpoint, not in the agents)
    "ppo_lagrangian": Algorithm("saint_torchrl.method.lagrangian:make_lagrangian_agents", PPOSettings),
    # every equipped vehicle its own agent (environment.multi_agent): one policy shared by the slots
    "ippo": Algorithm("saint_torchrl.method.marl_learners:make_ippo_agents", PPOSettings, ("max_agents",)),
    "mappo": Algorithm("saint_torchrl.method.marl_learners:make_mappo_agents", PPOSettings, ("max_agents",)),
}


def algorithm_settings(algorithm: str) -> type:
    """The settings dataclass of ``algorithm``'s agents; a name not in :data:`ALGORITHMS` reads as DQN.

    (A config saved before runs recorded their algorithm is a DQN run's.)
    """
    return ALGORITHMS.get(algorithm, ALGORITHMS["dqn"]).settings


def agent_builder(algorithm: str) -> Callable[..., Any]:
    """The function that builds ``algorithm``'s agents (its module imported now).

    Raises:
        ValueError: an algorithm not in :data:`ALGORITHMS`.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {tuple(ALGORITHMS)}, got {algorithm!r}")
    module, _, function = ALGORITHMS[algorithm].builder.partition(":")
    return getattr(importlib.import_module(module), function)
