"""SAINT-ACC's agents: Table 1 Q-networks, exploration, and the hierarchical policy.

One decision flows through the policy as (docs/design.md)::

    observation -> TTC Q-net -> ("ttc", "action") -> e-greedy -> [hold for K steps]
                -> ("ttc", "threshold") = TTC* (environment.actions)
    observation with feature 11 := TTC* -> ("acc", "observation") -> ACC Q-net
                -> ("acc", "action") -> e-greedy

Zhu and the ablation replace the TTC part with :class:`ConstantThreshold`.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import EGreedyModule, QValueActor

from saint_torchrl.environment.actions import (
    GAP_ACTIONS,
    TTC_ACTIONS,
    action_of_ttc_threshold,
    ttc_threshold_of_action,
)
from saint_torchrl.environment.traffic import OBSERVATION_SIZE, threshold_of_observation, with_threshold

__all__ = [
    "ACC_OBSERVATION_KEY",
    "ConstantThreshold",
    "ExponentialEGreedy",
    "GreedyDecision",
    "InputNorm",
    "ThresholdIntoObservation",
    "TTCHold",
    "acc_next_observation",
    "make_acc_actor",
    "make_hierarchical_policy",
    "make_q_network",
    "make_ttc_actor",
]

ACC_OBSERVATION_KEY = ("acc", "observation")


class InputNorm(nn.BatchNorm1d):
    """Table 1's input batch normalisation, usable for batch-1 acting.

    Batch statistics are used (and running statistics updated) only when the online
    network trains on a batch of more than one sample, i.e. in the loss with gradients
    on. Acting (collectors run without gradients) and the target network (its weights
    are detached copies, ``requires_grad=False``) use the running statistics, as Keras'
    ``predict`` does; :class:`HardUpdateWithStatistics` copies them to the target.
    Accepts any leading shape.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        flat = x.reshape(-1, x.shape[-1])
        online = self.weight is None or self.weight.requires_grad
        use_batch = self.training and torch.is_grad_enabled() and online and flat.shape[0] > 1
        out = nn.functional.batch_norm(
            flat,
            self.running_mean,
            self.running_var,
            self.weight,
            self.bias,
            training=use_batch,
            momentum=self.momentum,
            eps=self.eps,
        )
        return out.reshape(x.shape)


def make_q_network(
    n_actions: int, observation_size: int = OBSERVATION_SIZE, hidden: int = 30, init_std: float = 0.05
) -> nn.Sequential:
    """Table 1: input batch-norm, 13 -> 30 ReLU -> actions (linear), normal init.

    ``init_std`` 0.05 is Keras' ``random_normal`` default, the paper's initialiser.
    """
    network = nn.Sequential(
        InputNorm(observation_size),
        nn.Linear(observation_size, hidden),
        nn.ReLU(),
        nn.Linear(hidden, n_actions),
    )
    for layer in network:
        if isinstance(layer, nn.Linear):
            nn.init.normal_(layer.weight, std=init_std)
            nn.init.zeros_(layer.bias)
    return network


class ExponentialEGreedy(EGreedyModule):
    """e-greedy with the paper's schedule: eps <- max(eps * decay, eps_end) per step.

    Args:
        spec: the action spec.
        eps_init: Table 1's 1.0.
        eps_end: Table 1's 0.01.
        decay: Table 1's 0.99985.
        action_key: the action to perturb.

    Examples:
        >>> from torchrl.data import Categorical
        >>> from saint_torchrl.environment import GAP_ACTIONS
        >>> explore = ExponentialEGreedy(Categorical(GAP_ACTIONS), decay=0.5, action_key=("acc", "action"))
        >>> explore.step(2); round(float(explore.eps), 2)
        0.25
    """

    def __init__(
        self,
        spec,
        eps_init: float = 1.0,
        eps_end: float = 0.01,
        decay: float = 0.99985,
        *,
        action_key=("acc", "action"),
    ):
        if not 0 < decay <= 1:
            raise ValueError(f"decay must be in (0, 1], got {decay}")
        if not 0 <= eps_end <= eps_init <= 1:
            raise ValueError(f"need 0 <= eps_end <= eps_init <= 1, got {eps_end}, {eps_init}")
        super().__init__(spec, eps_init=float(eps_init), eps_end=float(eps_end), action_key=action_key)
        self.decay = float(decay)

    def step(self, frames: int = 1) -> None:
        self.eps.copy_(torch.clamp(self.eps * self.decay**frames, min=float(self.eps_end)))


def make_ttc_actor(network: nn.Module | None = None) -> QValueActor:
    """The TTC agent's greedy policy: observation -> ("ttc", "action") in 0..20."""
    return QValueActor(
        network if network is not None else make_q_network(TTC_ACTIONS),
        in_keys=["observation"],
        spec=Categorical(TTC_ACTIONS),
        action_space="categorical",
        action_key=("ttc", "action"),
        action_value_key=("ttc", "action_value"),
        chosen_action_value_key=("ttc", "chosen_action_value"),
    )


def make_acc_actor(network: nn.Module | None = None) -> QValueActor:
    """The ACC agent's greedy policy: ("acc", "observation") -> ("acc", "action") in 0..24."""
    return QValueActor(
        network if network is not None else make_q_network(GAP_ACTIONS),
        in_keys=[ACC_OBSERVATION_KEY],
        spec=Categorical(GAP_ACTIONS),
        action_space="categorical",
        action_key=("acc", "action"),
        action_value_key=("acc", "action_value"),
        chosen_action_value_key=("acc", "chosen_action_value"),
    )


class ThresholdIntoObservation(TensorDictModule):
    """Writes ("acc", "observation"): the observation with feature 11 set to the new TTC*.

    The env's feature 11 is the TTC* in force during the interval just finished; the
    ACC agent must see the one the TTC agent has just chosen for the coming interval.
    """

    def __init__(self):
        super().__init__(_ThresholdFn(), in_keys=["observation", ("ttc", "threshold")], out_keys=[ACC_OBSERVATION_KEY])


class _ThresholdFn(nn.Module):
    def forward(self, observation: torch.Tensor, threshold: torch.Tensor) -> torch.Tensor:
        return with_threshold(observation, threshold)


def acc_next_observation(data: TensorDictBase) -> TensorDictBase:
    """Adds ("next", "acc", "observation") to collected transitions for the ACC loss.

    The next decision's TTC* is not known at time t; the bootstrap uses the next
    observation as the env reports it, whose feature 11 is the TTC* in force during the
    interval (the TTC agent's choice, unchanged while it holds).
    """
    data.set(("next", *ACC_OBSERVATION_KEY), data.get(("next", "observation")).clone())
    return data


class _ThresholdOfAction(nn.Module):
    def forward(self, action: torch.Tensor) -> torch.Tensor:
        return ttc_threshold_of_action(action).unsqueeze(-1)


def threshold_writer() -> TensorDictModule:
    """("ttc", "action") -> ("ttc", "threshold") in seconds (the action contract)."""
    return TensorDictModule(_ThresholdOfAction(), in_keys=[("ttc", "action")], out_keys=[("ttc", "threshold")])


class ConstantThreshold(TensorDictModuleBase):
    """Stands in for the TTC agent with a fixed TTC* (Zhu: 4 s; the ablation: any).

    Args:
        threshold: TTC* in seconds, on the action grid 0, 0.5, ..., 10.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> td = ConstantThreshold(4.0)(TensorDict({"observation": torch.zeros(13)}))
        >>> td["ttc", "action"].item(), td["ttc", "threshold"].item()
        (8, 4.0)
    """

    in_keys = ["observation"]
    out_keys = [("ttc", "action"), ("ttc", "threshold")]

    def __init__(self, threshold: float):
        super().__init__()
        self.index = action_of_ttc_threshold(threshold, name="threshold")  # raises off the action grid
        self.threshold = ttc_threshold_of_action(self.index)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        batch = tensordict.batch_size
        tensordict.set(("ttc", "action"), torch.full(batch, self.index, dtype=torch.int64))
        tensordict.set(("ttc", "threshold"), torch.full((*batch, 1), self.threshold))
        return tensordict


class TTCHold(TensorDictModuleBase):
    """Lets the TTC agent decide every ``period`` ACC decisions and hold its choice between.

    Reads ``step_count`` (TorchRL's ``StepCounter``): off its decision steps, the TTC
    action is reset to the TTC* in force, which the observation carries (feature 11),
    so no state lives in the module and it survives ``ParallelEnv`` pipes.
    """

    in_keys = ["observation", "step_count", ("ttc", "action")]
    out_keys = [("ttc", "action")]

    def __init__(self, period: int):
        super().__init__()
        if not period >= 1:
            raise ValueError(f"period must be >= 1 ACC decisions, got {period}")
        self.period = int(period)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.period == 1:
            return tensordict
        tensordict.set(("ttc", "action"), self.held(tensordict, tensordict.get(("ttc", "action"))))
        return tensordict

    def held(self, tensordict: TensorDictBase, action: torch.Tensor) -> torch.Tensor:
        """``action`` where the TTC agent holds replaced by the action in force (step count, observation)."""
        if self.period == 1:
            return action
        step = tensordict.get("step_count").reshape(tensordict.batch_size)
        in_force = action_of_ttc_threshold(threshold_of_observation(tensordict.get("observation")))
        return torch.where(step % self.period != 0, in_force.to(action.dtype), action)


def make_hierarchical_policy(
    acc_actor: QValueActor,
    ttc_actor: QValueActor | None = None,
    *,
    constant_threshold: float | None = None,
    acc_explore: ExponentialEGreedy | None = None,
    ttc_explore: ExponentialEGreedy | None = None,
    ttc_period: int = 1,
) -> TensorDictSequential:
    """The dual-agent policy (SAINT-ACC), or the ACC agent under a constant TTC* (Zhu, ablation).

    Args:
        acc_actor: the ACC agent (:func:`make_acc_actor`).
        ttc_actor: the TTC agent (:func:`make_ttc_actor`); omit it with ``constant_threshold``.
        constant_threshold: a fixed TTC* in s instead of the TTC agent.
        acc_explore: the ACC agent's e-greedy module; omit it for the greedy policy.
        ttc_explore: the TTC agent's e-greedy module; omit it for the greedy policy.
        ttc_period: the TTC agent decides every ``ttc_period`` ACC decisions (needs
            ``StepCounter`` on the env when > 1).

    Examples:
        >>> policy = make_hierarchical_policy(make_acc_actor(), make_ttc_actor())
        >>> from tensordict import TensorDict
        >>> td = policy(TensorDict({"observation": torch.zeros(13)}))
        >>> td["ttc", "threshold"].shape, td["acc", "action"].shape
        (torch.Size([1]), torch.Size([]))
    """
    if (ttc_actor is None) == (constant_threshold is None):
        raise ValueError("give exactly one of ttc_actor and constant_threshold")
    if constant_threshold is not None:
        modules: list = [ConstantThreshold(constant_threshold)]
    else:
        modules = [ttc_actor]
        if ttc_explore is not None:
            modules.append(ttc_explore)
        if ttc_period > 1:
            modules.append(TTCHold(ttc_period))
        modules.append(threshold_writer())
    modules += [ThresholdIntoObservation(), acc_actor]
    if acc_explore is not None:
        modules.append(acc_explore)
    return TensorDictSequential(*modules)


class GreedyDecision(TensorDictModuleBase):
    """The greedy SAINT-ACC (or Zhu) decision in one module, for evaluation and deployment.

    Same outputs as :func:`make_hierarchical_policy` without exploration (TTC action and
    threshold, the ACC input, the ACC action) from the same Q-networks, computed on
    plain tensors: the composable version pays tensordict bookkeeping per sub-module
    (see ``benchmarks/decision_latency.py``). DQN training collects with its exploring
    subclass, :class:`~saint_torchrl.method.exploring_decision.ExploringDecision`.
    ``ttc_period > 1`` is not supported here (use the composable policy).

    Args:
        acc_network: the ACC agent's Q-network (``nn.Module`` on the 13 features).
        ttc_network: the TTC agent's Q-network, or ``None`` with ``constant_threshold``.
        constant_threshold: TTC* in s for Zhu and the ablation.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from saint_torchrl.environment import GAP_ACTIONS, TTC_ACTIONS
        >>> decide = GreedyDecision(make_q_network(GAP_ACTIONS), make_q_network(TTC_ACTIONS)).eval()
        >>> decide(TensorDict({"observation": torch.rand(13)}))["acc", "action"].shape
        torch.Size([])
    """

    in_keys = ["observation"]
    out_keys = [("ttc", "action"), ("ttc", "threshold"), ACC_OBSERVATION_KEY, ("acc", "action")]

    def __init__(
        self, acc_network: nn.Module, ttc_network: nn.Module | None = None, *, constant_threshold: float | None = None
    ):
        super().__init__()
        if (ttc_network is None) == (constant_threshold is None):
            raise ValueError("give exactly one of ttc_network and constant_threshold")
        self.acc_network, self.ttc_network = acc_network, ttc_network
        self.constant = ConstantThreshold(constant_threshold) if constant_threshold is not None else None

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        observation = tensordict.get("observation")
        ttc_action = self._ttc_action(tensordict, observation)
        threshold = ttc_threshold_of_action(ttc_action).unsqueeze(-1)
        acc_input = with_threshold(observation, threshold)
        tensordict.set(("ttc", "action"), ttc_action)
        tensordict.set(("ttc", "threshold"), threshold)
        tensordict.set(ACC_OBSERVATION_KEY, acc_input)
        tensordict.set(("acc", "action"), self._acc_action(tensordict, acc_input))
        return tensordict

    def _ttc_action(self, tensordict: TensorDictBase, observation: torch.Tensor) -> torch.Tensor:
        """The TTC action: the TTC agent's greedy one, or the constant TTC*'s."""
        if self.constant is not None:
            return torch.full(observation.shape[:-1], self.constant.index, dtype=torch.int64)
        return self.ttc_network(observation).argmax(-1)

    def _acc_action(self, tensordict: TensorDictBase, acc_input: torch.Tensor) -> torch.Tensor:
        """The ACC agent's greedy action on its input (the TTC* just chosen in feature 11)."""
        return self.acc_network(acc_input).argmax(-1)
