"""The method layer: SAINT-ACC's reward transforms, agents and DQN training.

It imports the environment layer and nothing above it.

=============  ===================================================================
 module         job
=============  ===================================================================
 rewards        reward transforms ``TTCReward``, ``ACCReward``, ``ZhuReward`` and
                their shared terms
 ttc_readings   what one FP / FN of R_TTC is: the readings as pure tensor functions
 agents         Table 1 Q-networks, e-greedy schedule, the hierarchical policy,
                constant TTC*, TTC hold, the fused greedy decision
 training       builders: env + rewards, ``Learner`` per agent, replay buffers,
                checkpoints and policy files
 trainer        ``TrainConfig`` and ``train``: the DQN training loop
=============  ===================================================================
"""

from __future__ import annotations

from saint_torchrl.method.agents import ConstantThreshold, GreedyDecision, make_hierarchical_policy
from saint_torchrl.method.rewards import ACCReward, RewardTransform, TTCReward, ZhuReward
from saint_torchrl.method.trainer import TrainConfig, train
from saint_torchrl.method.training import (
    AgentSettings,
    Agents,
    Learner,
    load_agents,
    load_greedy_policy,
    make_agents,
    make_env,
)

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
