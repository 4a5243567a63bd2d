"""PPO-Lagrangian: PPO under a limit on the mean episode cost, on TorchRL's pieces (OmniSafe's PPOLag).

A constrained MDP asks for the most reward with the mean episode cost J_C at most a limit d.
PPO-Lagrangian relaxes it to max over the policy, min over lambda >= 0 of J_R - lambda (J_C - d):

* every agent keeps its PPO learner (:mod:`saint_torchrl.method.ppo`: a ``ClipPPOLoss`` and
  its reward ``GAE``) and gains a cost critic, a ``ValueOperator`` on the same observation,
  whose ``GAE`` is TorchRL's run again with ``set_keys(reward="cost", ...)``;
* before a batch's update the multiplier takes one Adam step on
  ``-lambda (J_C - d)``, J_C the mean cost of the episodes that ended in the batch, and is
  projected onto lambda >= 0 (OmniSafe's ``Lagrange``): it grows while the episodes cost
  more than the limit and shrinks to 0 while they cost less;
* the advantage PPO's clipped surrogate sees is ``(A_R - lambda A_C) / (1 + lambda)``, A_R
  and A_C standardised over the batch (OmniSafe's standardised advantages). ``ClipPPOLoss``
  then normalises each minibatch's advantage as the PPO recipe does, so with lambda = 0 the
  update is PPO's.

The cost is every run's cost channel (:class:`~saint_torchrl.method.cost.SafetyCost`,
``RunConfig.cost``); with the hierarchy of SAINT-ACC both agents are constrained by the one
multiplier (the TTC agent's threshold shapes the ACC agent's driving). ``recipes/ppo_lagrangian.py``
is the command line; the run's ``policy.pt`` evaluates as any agent
(``recipes/evaluate.py --agent NAME=PATH``).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import cast

import torch
from tensordict import TensorDictBase
from torchrl.modules import ValueOperator
from torchrl.objectives import distance_loss
from torchrl.objectives.value import GAE

from saint_torchrl.method.cost import COST_KEY, mean_episode_cost
from saint_torchrl.method.cost_settings import LAGRANGIAN_INIT, LAGRANGIAN_LR, finite_number
from saint_torchrl.method.ppo import (
    PPOAlgorithm,
    PPOLearner,
    _mlp,
    agent_steps,
    estimate_advantage,
    make_ppo_agents,
    ppo_epochs,
    train_ppo,
)
from saint_torchrl.method.runs import ProgressFactory
from saint_torchrl.method.training import Agents, load_optimizer_state, make_adam
from saint_torchrl.method.training_configs import (  # torch-free, for --help; re-exported here
    ABLATION_TTC_THRESHOLD,
    TTC_PERIOD,
    ZHU_TTC_THRESHOLD,
    PPOLagrangianConfig,
    PPOSettings,
)

__all__ = [
    "ConstrainedLearner",
    "LagrangeMultiplier",
    "PPOLagrangian",
    "PPOLagrangianConfig",
    "lagrangian_advantage",
    "make_lagrangian_agents",
    "train_ppo_lagrangian",
]

logger = logging.getLogger(__name__)

COST_VALUE, COST_ADVANTAGE, COST_TARGET = "cost_value", "cost_advantage", "cost_value_target"


class LagrangeMultiplier:
    """The multiplier lambda >= 0 of the cost constraint, learnt by Adam as OmniSafe's ``Lagrange`` is.

    Args:
        cost_limit: d, the mean episode cost allowed (>= 0).
        init: lambda's initial value (>= 0).
        lr: Adam's learning rate (> 0).

    Examples:
        >>> multiplier = LagrangeMultiplier(cost_limit=10.0, init=0.0, lr=0.1)
        >>> [round(multiplier.update(25.0), 3) for _ in range(3)]  # the episodes cost more than the limit
        [0.1, 0.2, 0.3]
        >>> LagrangeMultiplier(cost_limit=-1.0)
        Traceback (most recent call last):
        ...
        ValueError: cost_limit must be a number >= 0, got -1.0
    """

    def __init__(self, cost_limit: float, init: float = LAGRANGIAN_INIT, lr: float = LAGRANGIAN_LR):
        for name, value in (("cost_limit", cost_limit), ("lagrangian_init", init)):
            if not (finite_number(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if not (finite_number(lr) and lr > 0):
            raise ValueError(f"lagrangian_lr must be a number > 0, got {lr!r}")
        self.cost_limit = float(cost_limit)
        self.multiplier = torch.nn.Parameter(torch.tensor(float(init)))
        self.optimizer = torch.optim.Adam([self.multiplier], lr=lr)

    @property
    def value(self) -> float:
        """lambda now."""
        return float(self.multiplier.detach())

    def update(self, mean_episode_cost: float) -> float:
        """One step on ``-lambda (J_C - d)``, then lambda projected onto [0, inf); returns the new lambda."""
        self.optimizer.zero_grad()
        loss = -self.multiplier * (float(mean_episode_cost) - self.cost_limit)
        loss.backward()
        self.optimizer.step()
        with torch.no_grad():
            self.multiplier.clamp_(min=0.0)
        return self.value

    def state_dict(self) -> dict:
        return {
            "cost_limit": self.cost_limit,
            "multiplier": self.multiplier.detach().clone(),
            "optimizer": self.optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        if float(state["cost_limit"]) != self.cost_limit:  # check_resumable says it first for a run's config
            raise ValueError(
                f"cost_limit={self.cost_limit:g} differs from the multiplier's cost_limit={state['cost_limit']:g}"
            )
        with torch.no_grad():
            self.multiplier.copy_(state["multiplier"])
        load_optimizer_state(self.optimizer, state["optimizer"])


@dataclasses.dataclass
class ConstrainedLearner(PPOLearner):
    """A PPO agent with a cost critic: its reward learner plus the value of the cost and its GAE."""

    agent: str
    cost_critic: ValueOperator
    cost_estimator: GAE
    cost_optimizer: torch.optim.Optimizer

    def state_dict(self) -> dict:
        return {
            **super().state_dict(),
            "cost_critic": self.cost_critic.state_dict(),
            "cost_optimizer": self.cost_optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.cost_critic.load_state_dict(state["cost_critic"])
        load_optimizer_state(self.cost_optimizer, state["cost_optimizer"])


def _constrained(agent: str, learner: PPOLearner, settings: PPOSettings, *, fused: bool) -> ConstrainedLearner:
    """``learner`` with a cost critic on its observation and the cost's GAE (the learner's own gamma)."""
    observation_key = learner.critic.in_keys[0]
    cost_critic = ValueOperator(_mlp(1, settings.hidden), in_keys=[observation_key], out_keys=[(agent, COST_VALUE)])
    gamma = float(
        cast(torch.Tensor, learner.loss.value_estimator.gamma)
    )  # the agent's own (the TTC agent's spans its period)
    estimator = GAE(gamma=gamma, lmbda=settings.lmbda, value_network=cost_critic)
    estimator.set_keys(
        reward=COST_KEY,
        value=(agent, COST_VALUE),
        advantage=(agent, COST_ADVANTAGE),
        value_target=(agent, COST_TARGET),
        done="done",
        terminated="terminated",
    )
    return ConstrainedLearner(
        **{field.name: getattr(learner, field.name) for field in dataclasses.fields(PPOLearner)},
        agent=agent,
        cost_critic=cost_critic,
        cost_estimator=estimator,
        cost_optimizer=make_adam(cost_critic.parameters(), settings.lr, fused=fused),
    )


def make_lagrangian_agents(
    method: str,
    settings: PPOSettings = PPOSettings(),
    *,
    ttc_period: int = TTC_PERIOD,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ablation_threshold: float = ABLATION_TTC_THRESHOLD,
    fused_adam: bool = False,
) -> Agents:
    """:func:`~saint_torchrl.method.ppo.make_ppo_agents`' agents, each with a cost critic.

    The actors are PPO's (their weights are drawn first, as a PPO run's), so a policy file
    loads and evaluates as a PPO agent's does.

    Args:
        method: ``"saint"``, ``"zhu"`` or ``"ablation_trained"``.
        settings: the learners' hyperparameters (the cost critic's as the reward critic's).
        ttc_period: the TTC agent decides every this many ACC decisions.
        zhu_threshold: s, Zhu's fixed TTC*.
        ablation_threshold: s, the fixed TTC* of ``ablation_trained``.
        fused_adam: the optimisers' fused Adam kernel.

    Examples:
        >>> agents = make_lagrangian_agents("zhu")
        >>> type(agents["acc"]).__name__, agents["acc"].cost_estimator.tensor_keys.reward
        ('ConstrainedLearner', 'cost')
    """
    agents = make_ppo_agents(
        method,
        settings,
        ttc_period=ttc_period,
        zhu_threshold=zhu_threshold,
        ablation_threshold=ablation_threshold,
        fused_adam=fused_adam,
    )
    learners = {name: _constrained(name, learner, settings, fused=fused_adam) for name, learner in agents.items()}
    return Agents(learners, agents.policy, agents.greedy_policy)


def _standardised(values: torch.Tensor) -> torch.Tensor:
    return (values - values.mean()) / values.std(correction=0).clamp_min(1e-6)


def lagrangian_advantage(reward_advantage: torch.Tensor, cost_advantage: torch.Tensor, multiplier: float):
    """OmniSafe's PPOLag surrogate advantage: ``(A_R - lambda A_C) / (1 + lambda)``, A_R and A_C standardised.

    Examples:
        >>> a_r, a_c = torch.tensor([1.0, -1.0]), torch.tensor([-1.0, 1.0])
        >>> lagrangian_advantage(a_r, a_c, 0.0), lagrangian_advantage(a_r, a_c, 1.0)
        (tensor([ 1., -1.]), tensor([ 1., -1.]))
    """
    if not multiplier >= 0:
        raise ValueError(f"the Lagrange multiplier must be >= 0, got {multiplier}")
    return (_standardised(reward_advantage) - multiplier * _standardised(cost_advantage)) / (1.0 + multiplier)


def constrained_update(
    learner: ConstrainedLearner, steps: TensorDictBase, settings: PPOSettings, multiplier: float
) -> dict[str, float]:
    """One agent's PPO-Lagrangian update: both GAEs, the Lagrangian advantage, PPO's epochs and the cost critic's.

    ``steps`` (time last) hold the agent's reward and ``("next", "cost")`` as ``[..., 1]``. Returns
    PPO's logs plus ``loss_cost_critic``.
    """
    agent = learner.agent
    estimate_advantage(learner, steps)
    with torch.no_grad():
        learner.cost_estimator(steps)
    advantage = lagrangian_advantage(
        steps.get(learner.loss.tensor_keys.advantage), steps.get((agent, COST_ADVANTAGE)), multiplier
    )
    steps.set(learner.loss.tensor_keys.advantage, advantage)
    parameters = list(learner.cost_critic.parameters())

    def cost_critic_step(minibatch: TensorDictBase) -> torch.Tensor:
        value = learner.cost_critic(minibatch.select(*learner.cost_critic.in_keys)).get((agent, COST_VALUE))
        loss = settings.critic_coef * distance_loss(value, minibatch.get((agent, COST_TARGET)), "smooth_l1").mean()
        learner.cost_optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(parameters, settings.max_grad_norm)
        learner.cost_optimizer.step()
        return loss.detach()

    logs = ppo_epochs(learner, steps, settings, also=cost_critic_step)
    logs["loss_cost_critic"] = logs.pop("loss_also")
    return logs


class PPOLagrangian(PPOAlgorithm):
    """PPO-Lagrangian in :func:`~saint_torchrl.method.ppo.train_ppo`'s loop: a cost critic per agent and lambda.

    Per batch: lambda's step from the mean cost of the episodes that ended in it (none ended:
    lambda stays), then each agent's :func:`constrained_update` with the new lambda. Logs
    ``lagrangian`` (lambda) and each agent's ``loss_cost_critic``; the checkpoint keeps lambda
    and its optimiser (``"lagrangian"``).

    Args:
        cfg: the run (its ``cost_limit``, ``lagrangian_init``, ``lagrangian_lr``).

    Examples:
        >>> PPOLagrangian(PPOLagrangianConfig(cost_limit=5.0)).multiplier.cost_limit
        5.0
    """

    def __init__(self, cfg: PPOLagrangianConfig):
        cfg.validate()
        self.multiplier = LagrangeMultiplier(cfg.cost_limit, cfg.lagrangian_init, cfg.lagrangian_lr)

    def make_agents(self, cfg) -> Agents:
        return make_lagrangian_agents(cfg.method, cfg.agent, **cfg.hierarchy(), fused_adam=cfg.fused_adam)

    def update(self, agents: Agents, data: TensorDictBase, cfg, metrics: dict) -> None:
        episode_cost = mean_episode_cost(data)
        if episode_cost is not None:  # OmniSafe updates lambda before the policy, from the last episodes
            self.multiplier.update(episode_cost)
            logger.debug("lambda %.4f after a mean episode cost of %.2f", self.multiplier.value, episode_cost)
        multiplier = self.multiplier.value
        metrics["lagrangian"] = multiplier
        # the cost as a per-step signal beside the rewards ([..., 1], float32) for the cost critics and GAE
        signal = data.exclude(("next", COST_KEY))  # the batch's tensors, a structure of its own
        signal.set(("next", COST_KEY), data.get(("next", COST_KEY)).unsqueeze(-1).to(torch.float32))
        for name, learner in agents.items():
            if not isinstance(learner, ConstrainedLearner):
                raise TypeError(f"PPOLagrangian updates ConstrainedLearner agents, got {type(learner).__name__}")
            steps = agent_steps(signal, name, cfg, extra_rewards=(("next", COST_KEY),))
            for key, value in constrained_update(learner, steps, cfg.agent, multiplier).items():
                metrics[f"{name}/{key}"] = value

    def state_dict(self) -> dict:
        return {"lagrangian": self.multiplier.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.multiplier.load_state_dict(state["lagrangian"])


def train_ppo_lagrangian(cfg: PPOLagrangianConfig, progress: ProgressFactory | None = None) -> dict:
    """Trains the agents of ``cfg.method`` with PPO-Lagrangian; returns the run's summary.

    Args:
        cfg: the run; a negative ``cost_limit`` (or another bad value) fails before any SUMO starts.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
    """
    return train_ppo(cfg, progress, algorithm=PPOLagrangian(cfg))
