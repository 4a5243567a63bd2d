"""Per-agent reward transforms for the multi-agent view: R_ACC and Zhu's reward read per vehicle.

On a :class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv` each agent slot is one
equipped vehicle. These transforms write ``("agents", "reward")``, ``[..., N, 1]``: each slot's
reward from its own vehicle's column of ``traffic`` (``("agents", "traffic_index")``), zero
for slots that did not choose the interval's gap (no vehicle yet, gone, or just entered).

* :class:`AgentACCReward`: R_ACC_i = b1 * R_e + b2 * R_s,i + b3 * R_c,i. R_e is the segment's
  efficiency, the same +1 / -1 for every agent (the paper's, with its readings); R_s,i is the
  safety term of vehicle i alone: log(TTC_i / TTC*) at its sub-steps with 0 <= TTC_i <= TTC*,
  averaged over the interval's sub-steps (summed over the agents it is the fleet's R_s over the
  agents' vehicles); R_c,i = -min(jerk_i^2 / (2 a / dt)^2, 1) with its own jerk (0 without a
  valid one). TTC* is the env's fixed one (``initial_ttc_threshold``: the multi-agent env has no
  TTC agent).
* :class:`AgentZhuReward`: Zhu et al.'s per-vehicle reward as they wrote it, averaged over the
  vehicle's sub-steps on the segment: F_TTC (log(TTC / 4) below 4 s) + F_e (lognormal pdf of
  its time headway, -1 at a headway <= 0) - 100 per collision it drove into (charged once),
  plus F_jerk of its own jerk on the paper's comfort scale.

Examples:
    >>> from torchrl.envs import TransformedEnv
    >>> from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
    >>> from saint_torchrl.method.agent_rewards import AgentACCReward
    >>> env = MultiAgentHighwayEnv("onramp", max_agents=32, penetration_rate=0.4, seed=1, episode_length=10)
    >>> env = TransformedEnv(env, AgentACCReward())
    >>> env.rollout(4, break_when_any_done=False)["next", "agents", "reward"].shape
    torch.Size([4, 32, 1])
    >>> env.close()
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from saint_torchrl.environment import measures
from saint_torchrl.method.rewards import (
    TRAFFIC,
    ACCReward,
    ZhuReward,
    _base_env_attribute,
    log_ttc_penalty,
    lognormal_pdf,
)
from saint_torchrl.method.training_configs import (
    DEFAULT_EFFICIENCY,
    PAPER_BETA,
    ZHU_COLLISION_PENALTY,
    ZHU_TTC_THRESHOLD,
)

__all__ = ["AGENTS", "AgentACCReward", "AgentZhuReward", "agent_columns"]

AGENTS = "agents"
INDEX = (AGENTS, "traffic_index")


def agent_columns(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Each agent's column of a per-vehicle tensor: [..., S] -> [..., N], or [..., K, S] -> [..., K, N].

    ``index`` [..., N]: each agent's column.

    Slots with index -1 read column 0: mask them (``index >= 0``).
    """
    safe = index.clamp(min=0)
    if values.dim() == index.dim():
        return values.gather(-1, safe)
    return values.gather(-1, safe.unsqueeze(-2).expand(*values.shape[:-1], index.shape[-1]))


class _PerAgent:
    """What a per-agent reward adds to a fleet one: ``[..., N, 1]`` under the group, zero where no agent acted."""

    reward_key: tuple[str, ...]
    _agents: int | None = None

    def _check_key(self, reward_key) -> None:
        if not (isinstance(reward_key, tuple) and len(reward_key) == 2 and reward_key[0] == AGENTS):
            raise ValueError(f"reward_key must be ('agents', name): a per-agent reward, got {reward_key!r}")

    def agent_reward(self, tensordict, traffic, index, next_tensordict) -> torch.Tensor:
        raise NotImplementedError

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        traffic = next_tensordict.get(TRAFFIC, None)
        index = next_tensordict.get(INDEX, None)
        if traffic is None or index is None:
            raise KeyError(
                f"{type(self).__name__} reads ('next', 'traffic') and ('next', 'agents', 'traffic_index'): "
                "put it on a MultiAgentHighwayEnv, before TrafficSummary"
            )
        reward = self.agent_reward(tensordict, traffic, index, next_tensordict)
        reward = torch.where(index >= 0, reward, torch.zeros_like(reward)).to(torch.float32)
        next_tensordict.set(self.reward_key, reward.unsqueeze(-1))
        return next_tensordict

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        observation = output_spec["full_observation_spec"]
        if AGENTS not in observation.keys() or "traffic_index" not in observation[AGENTS].keys():
            raise KeyError(f"{type(self).__name__} needs a MultiAgentHighwayEnv (its ('agents', 'traffic_index'))")
        self._agents = observation[AGENTS].shape[-1]
        return super().transform_output_spec(output_spec)  # pyright: ignore[reportAttributeAccessIssue]

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        n = self._agents
        if n is None:
            raise RuntimeError(f"{type(self).__name__}: the agents' number is read from the env's specs first")
        if AGENTS not in reward_spec.keys():
            reward_spec[AGENTS] = Composite(shape=(*reward_spec.shape, n))
        reward_spec[self.reward_key] = Unbounded(shape=(*reward_spec.shape, n, 1), dtype=torch.float32)
        return reward_spec

    def _ttc_threshold(self, given: float | None) -> float:
        """TTC* in s: the parent env's (``ttc_threshold``), or the one given to a transform without an env."""
        parent = getattr(self, "parent", None)
        if parent is None:
            if given is None:
                raise ValueError(
                    f"{type(self).__name__} has no env to read TTC* from: put it on one or pass ttc_threshold"
                )
            return given
        value = float(_base_env_attribute(parent, "ttc_threshold"))
        if given is not None and given != value:
            raise ValueError(
                f"{type(self).__name__}(ttc_threshold={given}) disagrees with its env's TTC* {value} s: leave it out"
            )
        return value


class AgentACCReward(_PerAgent, ACCReward):
    """R_ACC per agent: the segment's efficiency, its own vehicle's TTC term and jerk (module docstring).

    Args:
        beta: (b1, b2, b3); the paper's (1, 1, 1).
        min_ttc: s, floor of TTC_i in the log.
        reward_key: where the reward goes, ``("agents", name)``.
        efficiency: the reading of R_e, one of :data:`~saint_torchrl.method.rewards.EFFICIENCY_READINGS`.
        decision_interval: s, only for a transform used without an env (on an env it is read from it).
        accel_bound: m/s^2, likewise.
        ttc_threshold: s, TTC*, likewise (the env's is its ``initial_ttc_threshold``).

    Examples:
        >>> AgentACCReward().reward_key
        ('agents', 'reward')
    """

    def __init__(
        self,
        beta: tuple[float, float, float] = PAPER_BETA,
        *,
        min_ttc: float = 0.1,
        reward_key: tuple[str, str] = (AGENTS, "reward"),
        efficiency: str = DEFAULT_EFFICIENCY,
        decision_interval: float | None = None,
        accel_bound: float | None = None,
        ttc_threshold: float | None = None,
    ):
        self._check_key(reward_key)
        if ttc_threshold is not None and not ttc_threshold >= 0:
            raise ValueError(f"ttc_threshold must be >= 0 s, got {ttc_threshold}")
        super().__init__(
            beta,
            min_ttc=min_ttc,
            reward_key=reward_key,
            efficiency=efficiency,
            decision_interval=decision_interval,
            accel_bound=accel_bound,
        )
        self.given_ttc_threshold = ttc_threshold

    def agent_reward(self, tensordict, traffic, index, next_tensordict) -> torch.Tensor:
        b1, b2, b3 = self.beta
        ttc = agent_columns(traffic["time_to_collision"], index)  # [..., K, N]
        valid = agent_columns(traffic["valid"], index)
        star = self._ttc_threshold(self.given_ttc_threshold)
        safety = log_ttc_penalty(ttc, star, valid, self.min_ttc).mean(-2)  # [..., N]
        jerk = agent_columns(traffic["jerk"], index)
        jerk_valid = agent_columns(traffic["jerk_valid"], index)
        comfort = -torch.where(jerk_valid, jerk**2 / self.jerk_bound, torch.zeros_like(jerk)).clamp(max=1.0)
        return b1 * self.efficiency(traffic) + b2 * safety + b3 * comfort  # R_e [..., 1] for every agent


class AgentZhuReward(_PerAgent, ZhuReward):
    """Zhu et al.'s reward per agent, from its own vehicle (module docstring).

    Args:
        ttc_threshold: s, Zhu's fixed TTC* (4).
        collision_penalty: charged per collision the agent's vehicle drove into (Zhu et al.: 100).
        min_ttc: s.
        reward_key: where the reward goes, ``("agents", name)``.
        decision_interval: s, only for a transform used without an env.
        accel_bound: m/s^2, only for a transform used without an env.

    Examples:
        >>> AgentZhuReward().collision_penalty
        100.0
    """

    def __init__(
        self,
        ttc_threshold: float = ZHU_TTC_THRESHOLD,
        *,
        collision_penalty: float = ZHU_COLLISION_PENALTY,
        min_ttc: float = 0.1,
        reward_key: tuple[str, str] = (AGENTS, "reward"),
        decision_interval: float | None = None,
        accel_bound: float | None = None,
    ):
        self._check_key(reward_key)
        super().__init__(
            ttc_threshold,
            collision_penalty=collision_penalty,
            min_ttc=min_ttc,
            reward_key=reward_key,
            decision_interval=decision_interval,
            accel_bound=accel_bound,
        )

    def read_keys(self) -> tuple[str, ...]:
        return ("valid", "time_to_collision", "gap", "speed", "jerk", "jerk_valid")

    def agent_reward(self, tensordict, traffic, index, next_tensordict) -> torch.Tensor:
        valid = agent_columns(traffic["valid"], index)  # [..., K, N]
        f_ttc = log_ttc_penalty(
            agent_columns(traffic["time_to_collision"], index), self.ttc_threshold, valid, self.min_ttc
        )
        headway = measures.time_headway(agent_columns(traffic["gap"], index), agent_columns(traffic["speed"], index))
        f_e = torch.where(headway <= 0, torch.full_like(headway, -1.0), lognormal_pdf(headway))
        f_e = torch.where(valid, f_e, torch.zeros_like(f_e))
        count = valid.sum(-2).clamp(min=1)  # [..., N]
        jerk = agent_columns(traffic["jerk"], index)
        jerk_valid = agent_columns(traffic["jerk_valid"], index)
        f_jerk = -torch.where(jerk_valid, jerk**2 / self.jerk_bound, torch.zeros_like(jerk)).clamp(max=1.0)
        reward = (f_ttc.sum(-2) + f_e.sum(-2)) / count + f_jerk
        if self.collision_penalty:
            collisions = next_tensordict.get((AGENTS, "collisions"))
            reward = reward - self.collision_penalty * collisions.to(reward.dtype) / count
        return reward
