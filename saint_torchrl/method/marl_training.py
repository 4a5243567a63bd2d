"""IPPO and MAPPO trained on the multi-agent env: ``train_marl_ppo`` on a ``MARLPPOConfig``.

The run's plumbing is :class:`~saint_torchrl.method.runs.TrainingRun`'s, as for DQN and PPO
(collector, worker seeding, csv / offline wandb logs, atomic checkpoints, ``--resume``,
``policy.pt``, ``summary.json``); the env is :func:`make_marl_env` (a
:class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv` with a per-agent reward
and the fleet's cost channel), the learner :mod:`~saint_torchrl.method.marl_learners`'s (the mask in
GAE and in the loss). Per batch it logs, besides the traffic and the losses:

* ``agents/reward``: the mean reward over the (decision, slot) entries whose slot acted;
* ``agents/episode_reward``: per finished episode, the agents' summed rewards over the number
  of agents (equipped vehicles that held a slot): the mean return of an agent;
* ``cost`` and ``episode_cost``: the fleet's cost channel (:class:`~saint_torchrl.method.cost.SafetyCost`);
* ``agents/acting``: agents acting per decision; ``unslotted``: equipped vehicles in the network
  without a slot, per decision; ``unslotted_total``: per finished episode, those that found
  every slot used.

An episode can span batches: its running sums (:class:`EpisodeTally`) are in the checkpoint, so a
resumed run logs the same numbers. ``recipes/marl_ppo.py`` is the command line; the policy file
evaluates beside the other methods with ``recipes/evaluate.py --agent NAME=PATH``.
"""

from __future__ import annotations

import functools
from typing import cast

import torch
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, TransformedEnv

from saint_torchrl.environment.multi_agent import AGENTS, MultiAgentHighwayEnv
from saint_torchrl.environment.traffic import TrafficSummary
from saint_torchrl.method.agent_rewards import AgentACCReward, AgentZhuReward
from saint_torchrl.method.cost import CostSettings, EpisodeCost, SafetyCost
from saint_torchrl.method.marl_learners import MARLLearner, make_marl_agents, marl_ppo_update
from saint_torchrl.method.marl_settings import MARL_METHODS, MARLPPOConfig
from saint_torchrl.method.ppo import gradient_steps
from saint_torchrl.method.runs import ProgressFactory, TrainingRun
from saint_torchrl.method.training_configs import (
    DEFAULT_EFFICIENCY,
    PAPER_BETA,
    ZHU_COLLISION_PENALTY,
    ZHU_TTC_THRESHOLD,
)

__all__ = ["EpisodeTally", "MARLPPOConfig", "make_marl_env", "train_marl_ppo"]


def make_marl_env(
    method: str = "saint",
    *,
    seed: int = 0,
    max_agents: int,
    beta: tuple[float, float, float] = PAPER_BETA,
    efficiency: str = DEFAULT_EFFICIENCY,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    zhu_collision_penalty: float = ZHU_COLLISION_PENALTY,
    cost: CostSettings | None = CostSettings(),
    **env_kwargs,
) -> EnvBase:
    """The multi-agent training env: ``MultiAgentHighwayEnv`` + a per-agent reward + the fleet's cost.

    Args:
        method: the per-agent reward, ``"saint"`` (:class:`~saint_torchrl.method.agent_rewards.AgentACCReward`)
            or ``"zhu"`` (:class:`~saint_torchrl.method.agent_rewards.AgentZhuReward`).
        seed: base seed of the env's episodes.
        max_agents: the agent group's slots N.
        beta: R_ACC's weights (``"saint"``).
        efficiency: R_e's reading (``"saint"``).
        zhu_threshold: s, Zhu's TTC* in his reward (``"zhu"``).
        zhu_collision_penalty: Zhu's charge per collision an agent's vehicle drives into (``"zhu"``).
        cost: the fleet's cost channel (``"cost"``, ``"episode_cost"``); ``None``: none.
        **env_kwargs: passed to :class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv`.

    Examples:
        >>> env = make_marl_env("zhu", seed=1, max_agents=16, episode_length=10)
        >>> td = env.rollout(3, break_when_any_done=False)
        >>> td["next", "agents", "reward"].shape, td["next", "cost"].shape
        (torch.Size([3, 16, 1]), torch.Size([3]))
        >>> env.close()
    """
    if method not in MARL_METHODS:
        raise ValueError(f"method must be one of {', '.join(MARL_METHODS)} for the multi-agent env, got {method!r}")
    base = MultiAgentHighwayEnv(max_agents=max_agents, **env_kwargs)  # validates every argument; no SUMO yet
    if method == "saint":
        reward = AgentACCReward(beta, efficiency=efficiency)
    else:
        reward = AgentZhuReward(zhu_threshold, collision_penalty=zhu_collision_penalty)
    costs = [] if cost is None else [SafetyCost.from_settings(cost), EpisodeCost()]
    # the reward and the cost read the per-vehicle traffic, which TrafficSummary then drops
    env = TransformedEnv(base, Compose(reward, *costs, TrafficSummary()))
    env.set_seed(seed)
    env.observation_spec  # noqa: B018 (builds the specs: a misordered transform fails here)
    return env


class EpisodeTally:
    """The agents' running episode sums, per collector worker, across batches (checkpointed).

    Examples:
        >>> tally = EpisodeTally()
        >>> tally.state_dict()
        {'returns': None, 'seen': None}
    """

    def __init__(self):
        self.returns: torch.Tensor | None = None  # [W] the agents' rewards summed so far in each worker's episode
        self.seen: torch.Tensor | None = None  # [W, N] the slots that acted so far in it

    def state_dict(self) -> dict:
        return {"returns": self.returns, "seen": self.seen}

    def load_state_dict(self, state: dict) -> None:
        self.returns, self.seen = state["returns"], state["seen"]

    def add(self, data: TensorDictBase) -> dict[str, float]:
        """A batch ([W, T] or [T]): its per-agent metrics (module docstring), episodes closed where they end."""
        rows = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)
        acting = rows.get((AGENTS, "mask"))  # [W, T, N] the slots that chose the interval's gap
        reward = rows.get(("next", AGENTS, "reward")).squeeze(-1).to(torch.float64)  # 0 where no slot acted
        done = rows.get(("next", "done")).reshape(rows.shape)
        unslotted = rows.get(("next", "unslotted")).reshape(rows.shape)
        refused = rows.get(("next", "unslotted_total")).reshape(rows.shape)
        workers, slots = acting.shape[0], acting.shape[-1]
        if self.returns is None or self.seen is None or self.seen.shape != (workers, slots):
            self.returns = torch.zeros(workers, dtype=torch.float64)
            self.seen = torch.zeros(workers, slots, dtype=torch.bool)
        per_decision = reward.sum(-1)  # [W, T]
        returns, refusals = [], []
        for w in range(workers):
            start = 0
            for end in [*(done[w].nonzero().flatten() + 1).tolist(), None]:
                self.returns[w] += per_decision[w, start:end].sum()
                self.seen[w] |= acting[w, start:end].any(0)
                if end is None:
                    break
                returns.append(float(self.returns[w]) / max(int(self.seen[w].sum()), 1))
                refusals.append(float(refused[w, end - 1]))
                self.returns[w], self.seen[w] = 0.0, False
                start = end
        count = int(acting.sum())
        metrics = {
            f"{AGENTS}/reward": float(reward.sum()) / max(count, 1),
            f"{AGENTS}/acting": count / acting.shape[:2].numel(),
            "unslotted": float(unslotted.float().mean()),
        }
        if returns:
            metrics[f"{AGENTS}/episode_reward"] = sum(returns) / len(returns)
            metrics["unslotted_total"] = sum(refusals) / len(refusals)
        return metrics


def train_marl_ppo(cfg: MARLPPOConfig, progress: ProgressFactory | None = None) -> dict:
    """Trains IPPO or MAPPO (``cfg.algorithm``) on the multi-agent env; returns the run's summary.

    Per batch: GAE per slot along each worker's time axis, then ``agent.epochs`` passes of
    shuffled minibatches of whole decisions, both masked, the loss computed on the acting slots only
    (:func:`~saint_torchrl.method.marl_learners.marl_ppo_update`).

    Args:
        cfg: the run.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
    """
    cfg.validate()  # the multi-agent settings first (TrainingRun checks the run's own)
    make_env = functools.partial(
        make_marl_env,
        cfg.method,
        max_agents=cfg.max_agents,
        beta=cfg.beta,
        efficiency=cfg.efficiency,
        zhu_threshold=cfg.zhu_threshold,
        zhu_collision_penalty=cfg.zhu_collision_penalty,
        cost=cfg.cost,
        **cfg.env_kwargs(),
        **cfg.simulation_kwargs(),
    )
    run = TrainingRun(cfg, progress, make_env=make_env)  # seeds torch, checks the env, makes the run folder
    agents = make_marl_agents(
        cfg.algorithm, cfg.method, cfg.agent, max_agents=cfg.max_agents, fused_adam=cfg.fused_adam
    )
    learner = cast(MARLLearner, agents[AGENTS])  # the run's one learner, the slots' shared policy
    tally = EpisodeTally()
    state = run.resume()
    if state is not None:
        agents.load_state_dict(state["agents"])
        tally.load_state_dict(state["episode_tally"])

    def checkpoint() -> dict:
        return {"agents": agents.state_dict(), "episode_tally": tally.state_dict()}

    if run.remaining <= 0:
        return run.done_summary()
    for data in run.batches(agents.policy):
        metrics = run.traffic_metrics(data)
        data = data.exclude("traffic", ("next", "traffic"))
        metrics.update(tally.add(data))
        steps = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)  # time last: GAE's axis
        for key, value in marl_ppo_update(learner, steps, cfg.agent).items():
            metrics[f"{AGENTS}/{key}"] = value
        run.count_updates({AGENTS: gradient_steps(data.numel(), cfg.agent)})  # a minibatch of decisions a step
        if cfg.remote_workers:
            run.current_collector.update_policy_weights_()  # the new policy to the worker processes
        run.count_batch(data)
        # the per-agent metrics are the tally's: record's own reads a fleet agent's keys, which this run lacks
        run.record(data, metrics, (), checkpoint, postfix={"speed": f"{metrics['mean_speed']:.1f}"})
    return run.finish(checkpoint, agents)
