"""SAINT-ACC's two agents (or Zhu's ACC agent) trained with PPO instead of DQN.

The same env, reward transforms, hierarchy and run plumbing as the DQN recipe; what
changes is the learner of each agent: a categorical ``ProbabilisticActor`` (the policy
samples while collecting and takes the mode when evaluated), a value network, TorchRL's
``ClipPPOLoss`` with ``GAE``, all on the agent's nested keys (``set_keys``). The TTC agent
with a period K > 1 learns from its own steps, each spanning K ACC decisions
(:func:`~saint_torchrl.method.training.ttc_periods`). ``recipes/saint_ppo.py`` is the
command line; ``policy.pt`` loads in the evaluation harness as method ``ppo``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.traffic import OBSERVATION_SIZE
from saint_torchrl.method.agents import (
    ACC_OBSERVATION_KEY,
    acc_next_observation,
)
from saint_torchrl.method.runs import ProgressFactory, TrainingRun
from saint_torchrl.method.training import Agents, assemble_agents, load_optimizer_state, make_adam, ttc_periods
from saint_torchrl.method.training_configs import (  # PPOConfig, PPOSettings: torch-free, for --help; re-exported here
    ABLATION_TTC_THRESHOLD,
    TTC_PERIOD,
    ZHU_TTC_THRESHOLD,
    PPOConfig,
    PPOSettings,
)

__all__ = [
    "PPOAlgorithm",
    "PPOConfig",
    "PPOLearner",
    "PPOSettings",
    "agent_steps",
    "estimate_advantage",
    "gradient_steps",
    "make_ppo_agents",
    "ppo_epochs",
    "ppo_update",
    "train_ppo",
]

PPO_KEYS = ("action_log_prob", "state_value", "advantage", "value_target")
LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")


@dataclasses.dataclass
class PPOLearner:
    """One PPO agent: its logits network, the actor over it, the value network, loss and optimiser."""

    network: nn.Module
    actor: ProbabilisticActor
    critic: ValueOperator
    loss: ClipPPOLoss
    optimizer: torch.optim.Optimizer

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        load_optimizer_state(self.optimizer, state["optimizer"])


def _mlp(outputs: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(OBSERVATION_SIZE, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, outputs)
    )


def _learner(
    agent: str, n_actions: int, observation_key, settings: PPOSettings, *, gamma: float, fused: bool = False
) -> PPOLearner:
    """One agent's PPO learner; ``gamma`` is the agent's own (the TTC agent's spans its period)."""
    network = _mlp(n_actions, settings.hidden)
    logits = TensorDictModule(network, in_keys=[observation_key], out_keys=[(agent, "logits")])
    actor = ProbabilisticActor(
        logits,
        in_keys={"logits": (agent, "logits")},
        out_keys=[(agent, "action")],
        distribution_class=Categorical,
        return_log_prob=True,
        log_prob_key=(agent, "action_log_prob"),
    )
    critic = ValueOperator(_mlp(1, settings.hidden), in_keys=[observation_key], out_keys=[(agent, "state_value")])
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=settings.clip_epsilon,
        entropy_coeff=settings.entropy_coef,
        critic_coeff=settings.critic_coef,
        normalize_advantage=True,
    )
    loss.set_keys(
        action=(agent, "action"),
        sample_log_prob=(agent, "action_log_prob"),
        value=(agent, "state_value"),
        advantage=(agent, "advantage"),
        value_target=(agent, "value_target"),
        reward=(agent, "reward"),
        done="done",
        terminated="terminated",
    )
    loss.make_value_estimator(gamma=gamma, lmbda=settings.lmbda)
    optimizer = make_adam(loss.parameters(), settings.lr, fused=fused)
    return PPOLearner(network, actor, critic, loss, optimizer)


def make_ppo_agents(
    method: str,
    settings: PPOSettings = PPOSettings(),
    *,
    ttc_period: int = TTC_PERIOD,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ablation_threshold: float = ABLATION_TTC_THRESHOLD,
    fused_adam: bool = False,
) -> Agents:
    """SAINT-ACC's TTC and ACC agents (or one ACC agent under a constant TTC*) as PPO learners.

    Args:
        method: ``"saint"`` (TTC + ACC agents), ``"zhu"`` or ``"ablation_trained"`` (an
            ACC agent under a fixed TTC*).
        settings: the learners' hyperparameters.
        ttc_period: the TTC agent decides every this many ACC decisions.
        zhu_threshold: s, Zhu's fixed TTC*.
        ablation_threshold: s, the fixed TTC* of ``ablation_trained``.
        fused_adam: the optimisers' fused Adam kernel (:func:`~saint_torchrl.method.training.make_adam`;
            not the same bits).

    Examples:
        >>> from tensordict import TensorDict
        >>> agents = make_ppo_agents("saint")
        >>> td = agents.policy(TensorDict({"observation": torch.zeros(13)}))
        >>> sorted(agents), td["ttc", "action_log_prob"].shape
        (['acc', 'ttc'], torch.Size([]))
    """

    def learner(agent: str, gamma: float) -> PPOLearner:
        n_actions, observation_key = (
            (GAP_ACTIONS, ACC_OBSERVATION_KEY) if agent == "acc" else (TTC_ACTIONS, "observation")
        )
        return _learner(agent, n_actions, observation_key, settings, gamma=gamma, fused=fused_adam)

    # the greedy decision takes the mode of each categorical: the argmax of its logits
    return assemble_agents(
        method,
        learner,
        gamma=settings.gamma,
        ttc_period=ttc_period,
        zhu_threshold=zhu_threshold,
        ablation_threshold=ablation_threshold,
    )


def agent_steps(data: TensorDictBase, name: str, cfg: PPOConfig, *, extra_rewards: tuple = ()) -> TensorDictBase:
    """An agent's steps with the time dimension last (GAE runs along it).

    ``extra_rewards`` are further ``("next", ...)`` entries the agent learns from (a cost),
    summed over a TTC period as its reward is (:func:`~saint_torchrl.method.training.ttc_periods`).
    """
    if name == "acc":
        batch = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)
        keys = [
            ACC_OBSERVATION_KEY,
            ("acc", "action"),
            ("acc", "action_log_prob"),
            ("next", *ACC_OBSERVATION_KEY),
            ("next", "acc", "reward"),
            ("next", "done"),
            ("next", "terminated"),
            *extra_rewards,
        ]
        return batch.select(*keys)
    return ttc_periods(
        data, cfg.ttc_period, cfg.agent.gamma, extra_keys=(("ttc", "action_log_prob"),), extra_rewards=extra_rewards
    )


def estimate_advantage(learner: PPOLearner, steps: TensorDictBase) -> None:
    """GAE along the steps' last (time) dimension: the agent's advantage and value target, in place."""
    with torch.no_grad():
        learner.loss.value_estimator(
            steps, params=learner.loss.critic_network_params, target_params=learner.loss.target_critic_network_params
        )


# a further step per minibatch (a second critic's): minibatch -> its loss, detached
MinibatchStep = Callable[[TensorDictBase], torch.Tensor]


def ppo_epochs(
    learner: PPOLearner, steps: TensorDictBase, settings: PPOSettings, *, also: MinibatchStep | None = None
) -> dict[str, float]:
    """``settings.epochs`` passes of shuffled minibatches through the agent's ``ClipPPOLoss`` (advantage given).

    ``also`` runs after each minibatch's PPO step on the same minibatch (its mean loss is
    returned as ``loss_also``). Returns the mean ``loss`` (objective + critic + entropy
    terms), ``loss_critic`` and ``entropy`` over the updates.
    """
    flat = steps.reshape(-1)
    parameters = list(learner.loss.parameters())
    logged: list[torch.Tensor] = []  # each step's terms, read once after the epochs (no sync per step)
    also_logged: list[torch.Tensor] = []
    for _ in range(settings.epochs):
        for indices in torch.randperm(flat.numel()).split(settings.minibatch_size):
            minibatch = flat[indices]
            terms = learner.loss(minibatch)
            loss = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
            learner.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(parameters, settings.max_grad_norm)
            learner.optimizer.step()
            logged.append(torch.stack([terms[key].detach() for key in LOSS_TERMS]))
            if also is not None:
                also_logged.append(also(minibatch))
    updates = len(logged)
    sums = dict.fromkeys(LOSS_TERMS, 0.0)
    for values in torch.stack(logged).tolist():  # summed in the order, and as Python floats, as before
        for key, value in zip(LOSS_TERMS, values):
            sums[key] += value
    entropy = -sums["loss_entropy"] / updates / settings.entropy_coef if settings.entropy_coef else float("nan")
    out = {"loss": sum(sums.values()) / updates, "loss_critic": sums["loss_critic"] / updates, "entropy": entropy}
    if also_logged:
        out["loss_also"] = torch.stack(also_logged).mean().item()
    return out


def gradient_steps(decisions: int, settings: PPOSettings) -> int:
    """The gradient steps :func:`ppo_update` takes on a batch of ``decisions`` steps: a minibatch each, per epoch.

    Examples:
        >>> gradient_steps(840, PPOSettings())  # 10 epochs of 14 minibatches (13 of 64, one of 8)
        140
    """
    return settings.epochs * -(-decisions // settings.minibatch_size)


def ppo_update(learner: PPOLearner, steps: TensorDictBase, settings: PPOSettings) -> dict[str, float]:
    """GAE along the steps' last (time) dimension, then ``settings.epochs`` passes of shuffled minibatches.

    Returns the mean ``loss`` (objective + critic + entropy terms), ``loss_critic`` and
    ``entropy`` over the updates.
    """
    estimate_advantage(learner, steps)
    return ppo_epochs(learner, steps, settings)


class PPOAlgorithm:
    """What :func:`train_ppo`'s loop asks of its algorithm: the agents, a batch's update, its own state.

    PPO's is this class; a variant of PPO subclasses it and runs in the same loop
    (:class:`~saint_torchrl.method.lagrangian.PPOLagrangian`).

    Examples:
        >>> agents = PPOAlgorithm().make_agents(PPOConfig(method="zhu"))
        >>> sorted(agents), PPOAlgorithm().state_dict()
        (['acc'], {})
    """

    def make_agents(self, cfg: PPOConfig) -> Agents:
        """The run's agents (torch already seeded by the run)."""
        return make_ppo_agents(cfg.method, cfg.agent, **cfg.hierarchy(), fused_adam=cfg.fused_adam)

    def update(self, agents: Agents, data: TensorDictBase, cfg: PPOConfig, metrics: dict) -> None:
        """One batch's updates of every agent; what they log goes into ``metrics``."""
        for name, learner in agents.items():
            for key, value in ppo_update(learner, agent_steps(data, name, cfg), cfg.agent).items():
                metrics[f"{name}/{key}"] = value

    def state_dict(self) -> dict:
        """What the algorithm keeps besides the agents (a checkpoint's further entries)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict`'s entries from a checkpoint's ``state``."""


def train_ppo(cfg: PPOConfig, progress: ProgressFactory | None = None, algorithm: PPOAlgorithm | None = None) -> dict:
    """Trains the agents of ``cfg.method`` with PPO; returns the run's summary (also in ``summary.json``).

    Per batch: GAE per agent along each worker's time axis (once, before the epochs),
    then ``agent.epochs`` passes of shuffled minibatches through each agent's ``ClipPPOLoss``.

    Args:
        cfg: the run.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
        algorithm: what builds and updates the agents (PPO's, :class:`PPOAlgorithm`, by default).
    """
    algorithm = algorithm or PPOAlgorithm()
    run = TrainingRun(cfg, progress)  # seeds torch, checks the env's arguments, makes the run folder
    agents = algorithm.make_agents(cfg)
    state = run.resume()
    if state is not None:
        agents.load_state_dict(state["agents"])
        algorithm.load_state_dict(state)

    def checkpoint() -> dict:
        return {"agents": agents.state_dict(), **algorithm.state_dict()}

    if run.remaining <= 0:
        return run.done_summary()
    for data in run.batches(agents.policy):
        metrics = run.traffic_metrics(data)
        data = data.exclude("traffic", ("next", "traffic"))
        acc_next_observation(data)
        algorithm.update(agents, data, cfg, metrics)
        # each agent's decisions in the batch (the TTC agent's: one a period), a minibatch step each per epoch
        run.count_updates(
            {
                name: gradient_steps(data.numel() // (cfg.ttc_period if name == "ttc" else 1), cfg.agent)
                for name in agents
            }
        )
        if cfg.remote_workers:
            run.current_collector.update_policy_weights_()  # the new policy to the worker processes
        run.count_batch(data)
        run.record(data, metrics, agents, checkpoint, postfix={"speed": f"{metrics['mean_speed']:.1f}"})
    return run.finish(checkpoint, agents)
