"""The method layer: SAINT-ACC's reward transforms, agents and DQN training.

It imports the environment layer and nothing above it.

| module | job |
|---|---|
| ``rewards`` | reward transforms ``TTCReward``, ``ACCReward``, ``ZhuReward`` and their shared terms |
| ``cost`` | the cost channel: ``SafetyCost`` (``("next", "cost")`` from a safety measure), ``EpisodeCost`` |
| ``cost_settings`` | ``CostSettings`` and the Lagrange multiplier's defaults, torch-free |
| ``ttc_readings`` | what one FP / FN of R_TTC is: the readings as pure tensor functions |
| ``agents`` | Table 1 Q-networks, e-greedy schedule, the hierarchical policy, constant TTC*, TTC hold |
| ``exploring_decision`` | ``ExploringDecision``: DQN collection's decision, both agents and their e-greedy, fused |
| ``training`` | builders: env + rewards, ``Learner`` per agent, replay buffers, Adam |
| ``dqn_update`` | ``DQNUpdate``: a batch's DQN steps, ``DQNLoss``'s arithmetic with less Python around it |
| ``checkpoints`` | trained runs on disk: checkpoints written atomically, policy files, the gradient steps' caveat |
| ``policy_file`` | ``PolicyFile``: the one reader of a policy file or checkpoint (checked, migrated, agents built) |
| ``algorithms`` | the algorithm dispatch: ``"dqn"``, ``"ppo"``, ``"ppo_lagrangian"`` to their builders and settings |
| ``runs`` | ``TrainingRun``: collector, worker seeding, logs, checkpoints, resume, policy file |
| ``trainer`` | ``TrainConfig`` and ``train``: the DQN training loop |
| ``ppo`` | PPO learners (``ClipPPOLoss`` + ``GAE`` per agent) and ``train_ppo`` |
| ``lagrangian`` | PPO-Lagrangian: a cost critic per agent, the Lagrange multiplier, ``train_ppo_lagrangian`` |
| ``gymnasium_view`` | ``SaintGymEnv``: the env with a reward transform as a ``gymnasium.Env`` |
| ``settings`` | the config dataclasses and the constants they default to, torch-free |

The names below are imported from their modules when first used (PEP 562), so that a
recipe's ``--help`` (``method.training_configs``) does not load torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saint_torchrl._lazy import lazy_exports

if TYPE_CHECKING:  # the same names, for type checkers and import-linter; at run time see _MODULES
    from saint_torchrl.method.agents import ConstantThreshold, GreedyDecision, make_hierarchical_policy
    from saint_torchrl.method.policy_file import load_agents, load_greedy_policy
    from saint_torchrl.method.rewards import ACCReward, RewardTransform, TTCReward, ZhuReward
    from saint_torchrl.method.trainer import train
    from saint_torchrl.method.training import Agents, Learner, make_agents, make_env
    from saint_torchrl.method.training_configs import AgentSettings, TrainConfig

__all__ = [
    "ACCReward",
    "AgentSettings",
    "Agents",
    "ConstantThreshold",
    "GreedyDecision",
    "Learner",
    "RewardTransform",
    "TTCReward",
    "TrainConfig",
    "ZhuReward",
    "load_agents",
    "load_greedy_policy",
    "make_agents",
    "make_env",
    "make_hierarchical_policy",
    "train",
]

# module -> the names imported from it on first use (the TYPE_CHECKING imports above, as data)
_MODULES = {
    "saint_torchrl.method.agents": ("ConstantThreshold", "GreedyDecision", "make_hierarchical_policy"),
    "saint_torchrl.method.policy_file": ("load_agents", "load_greedy_policy"),
    "saint_torchrl.method.rewards": ("ACCReward", "RewardTransform", "TTCReward", "ZhuReward"),
    "saint_torchrl.method.training_configs": ("AgentSettings", "TrainConfig"),
    "saint_torchrl.method.trainer": ("train",),
    "saint_torchrl.method.training": ("Agents", "Learner", "make_agents", "make_env"),
}
_EXPORTS, __getattr__, __dir__ = lazy_exports(__name__, globals(), _MODULES)
