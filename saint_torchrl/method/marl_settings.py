"""The settings of an IPPO or MAPPO run on the multi-agent env, torch-free (``recipes/marl_ppo.py``'s command line).

:class:`MARLPPOConfig` is a :class:`~saint_torchrl.method.training_configs.RunConfig` (the run's traffic,
budget, collection and output flags) with the algorithm, the agent slots and PPO's
hyperparameters (:class:`~saint_torchrl.method.training_configs.PPOSettings`, ``--agent.*``).
``method`` picks the per-agent reward: ``"saint"`` R_ACC per vehicle
(:class:`~saint_torchrl.method.agent_rewards.AgentACCReward`), ``"zhu"`` Zhu's reward per
vehicle (:class:`~saint_torchrl.method.agent_rewards.AgentZhuReward`). The R_TTC settings
(``alpha``, ``ttc_reading``, ``ttc_period``, ``ablation_threshold``) belong to a TTC agent,
which the multi-agent env does not have: TTC* is the env's fixed one.

Examples:
    >>> MARLPPOConfig(seed=3).run_dir(), MARLPPOConfig(algorithm="mappo", method="zhu").run_dir()
    (PosixPath('runs/ippo-saint-onramp-s3'), PosixPath('runs/mappo-zhu-onramp-s0'))
    >>> MARLPPOConfig(max_agents=0).validate()
    Traceback (most recent call last):
    ...
    ValueError: max_agents must be an integer >= 1 (agent slots), got 0
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from saint_torchrl.environment.agent_slots import DEFAULT_MAX_AGENTS

# the dataclass's __init__ reads its inherited fields' annotations (RunConfig's cost) in this module's names
from saint_torchrl.method.cost_settings import CostSettings  # noqa: F401
from saint_torchrl.method.training_configs import PPOSettings, RunConfig

__all__ = ["MARL_ALGORITHMS", "MARL_METHODS", "MARLPPOConfig"]

# "ippo": each slot's critic reads its own observation; "mappo": a centralised critic reads every slot's
MARL_ALGORITHMS = ("ippo", "mappo")
# the per-agent rewards: R_ACC of each agent's vehicle ("saint"), or Zhu's reward of it ("zhu")
MARL_METHODS = ("saint", "zhu")


@dataclasses.dataclass
class MARLPPOConfig(RunConfig):
    """Every hyperparameter of an IPPO or MAPPO run: the run's fields, the algorithm, the slots and ``agent``.

    Examples:
        >>> cfg = MARLPPOConfig(algorithm="mappo", max_agents=64)
        >>> cfg.algorithm, cfg.max_agents, cfg.agent.epochs
        ('mappo', 64, 10)
    """

    algorithm: str = "ippo"  # "ippo" (each slot's critic reads its own observation) or "mappo" (every slot's)
    method: str = "saint"  # the per-agent reward: "saint" (R_ACC of each vehicle) or "zhu" (Zhu's reward of each)
    max_agents: int = DEFAULT_MAX_AGENTS  # agent slots N: equipped vehicles of an episode with a gap of their own
    frames_per_batch: int = 840  # decisions per on-policy batch, all workers together (2 episodes)
    agent: PPOSettings = PPOSettings()  # the shared policy's and critic's hyperparameters (--agent.lr, ...)

    def run_dir(self) -> Path:
        return Path(self.out_dir or f"runs/{self.algorithm}-{self.method}-{self.scenario}-s{self.seed}")

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values."""
        if self.algorithm not in MARL_ALGORITHMS:
            raise ValueError(f"algorithm must be one of {', '.join(MARL_ALGORITHMS)}, got {self.algorithm!r}")
        if self.method not in MARL_METHODS:
            raise ValueError(
                f"method must be one of {', '.join(MARL_METHODS)} for the multi-agent env (a per-agent reward), "
                f"got {self.method!r}"
            )
        if isinstance(self.max_agents, bool) or not isinstance(self.max_agents, int) or self.max_agents < 1:
            raise ValueError(f"max_agents must be an integer >= 1 (agent slots), got {self.max_agents!r}")
        super().validate()
        self.agent.validate()
