"""The exploring SAINT-ACC (or Zhu) decision in one module: what DQN training collects with.

:func:`~saint_torchrl.method.agents.make_hierarchical_policy` with e-greedy modules composes one
decision from TorchRL modules: the TTC ``QValueActor``, its ``EGreedyModule``, the hold, the
threshold's writers, the ACC ``QValueActor``, its ``EGreedyModule``. Each pays tensordict
bookkeeping (keys looked up, sub-tensordicts made, outputs written): on the development machine
about 0.9 ms a decision, a sixth of the env's own step. :class:`ExploringDecision` computes the
same decision on plain tensors and draws the same random numbers in the same order, so a
training collects the same actions, bit for bit, and learns the same weights
(``tests/method/test_exploring_decision.py``). The composable policy stays the reference, and
the policy of PPO's agents, which sample instead.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Categorical, Composite
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import EGreedyModule

from saint_torchrl.method.agents import GreedyDecision, TTCHold

__all__ = ["ExploringDecision"]


class ExploringDecision(GreedyDecision):
    """The hierarchical decision with each agent's e-greedy exploration, fused into one module.

    What ``make_hierarchical_policy(acc_actor, ttc_actor, acc_explore=..., ttc_explore=...,
    ttc_period=...)`` writes for the collector (TTC action and threshold, the ACC agent's input,
    the ACC action), from the same Q-networks and e-greedy modules (their ``eps`` is the one the
    training loop decays), with the same random draws: per agent, a uniform number per row
    against epsilon, then a random action per row, as ``EGreedyModule`` draws them, the TTC
    agent first. The action values that ``QValueActor`` also writes are not written (nothing
    reads them from a collected batch). Explores under ``ExplorationType.RANDOM`` (the
    collector's) or no exploration type, and acts greedily under any other, as
    ``EGreedyModule`` does.

    Args:
        acc_network: the ACC agent's Q-network (on the 13 features, TTC* in feature 11).
        acc_explore: the ACC agent's e-greedy module (a ``Categorical`` spec without a mask).
        ttc_network: the TTC agent's Q-network, or ``None`` with ``constant_threshold``.
        ttc_explore: the TTC agent's e-greedy module, with ``ttc_network``.
        constant_threshold: TTC* in s for Zhu and the ablation.
        ttc_period: the TTC agent decides every this many ACC decisions (reads ``step_count``
            when > 1, as :class:`~saint_torchrl.method.agents.TTCHold` does).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Categorical, Composite
        >>> from saint_torchrl.environment import GAP_ACTIONS
        >>> from saint_torchrl.method.agents import ExponentialEGreedy, make_q_network
        >>> explore = ExponentialEGreedy(Categorical(GAP_ACTIONS), action_key=("acc", "action"))
        >>> decide = ExploringDecision(make_q_network(GAP_ACTIONS), explore, constant_threshold=4.0)
        >>> td = decide(TensorDict({"observation": torch.rand(3, 13)}, [3]))
        >>> td["acc", "action"].shape, td["ttc", "threshold"][0].item()
        (torch.Size([3]), 4.0)
    """

    def __init__(
        self,
        acc_network: nn.Module,
        acc_explore: EGreedyModule,
        ttc_network: nn.Module | None = None,
        ttc_explore: EGreedyModule | None = None,
        *,
        constant_threshold: float | None = None,
        ttc_period: int = 1,
    ):
        super().__init__(acc_network, ttc_network, constant_threshold=constant_threshold)
        if (ttc_network is None) != (ttc_explore is None):
            raise ValueError("give ttc_explore with ttc_network, and neither with constant_threshold")
        self.acc_explore, self.ttc_explore = acc_explore, ttc_explore
        self._acc_actions = _random_actions(acc_explore, "acc_explore")
        self._ttc_actions = _random_actions(ttc_explore, "ttc_explore") if ttc_explore is not None else None
        self.hold = TTCHold(ttc_period) if ttc_period > 1 and ttc_network is not None else None
        self.in_keys = ["observation", *(["step_count"] if self.hold is not None else [])]

    def _ttc_action(self, tensordict: TensorDictBase, observation: torch.Tensor) -> torch.Tensor:
        action = super()._ttc_action(tensordict, observation)
        if self.ttc_explore is None:  # Zhu, the ablation: the constant TTC*
            return action
        if _exploring():
            action = _explored(action, self.ttc_explore.eps, self._ttc_actions, tensordict.batch_size)
        return action if self.hold is None else self.hold.held(tensordict, action)

    def _acc_action(self, tensordict: TensorDictBase, acc_input: torch.Tensor) -> torch.Tensor:
        action = super()._acc_action(tensordict, acc_input)
        if _exploring():
            action = _explored(action, self.acc_explore.eps, self._acc_actions, tensordict.batch_size)
        return action


def _exploring() -> bool:
    """Whether e-greedy explores now: under ``ExplorationType.RANDOM`` (the collector's) or none."""
    return exploration_type() in (ExplorationType.RANDOM, None)


def _random_actions(explore: EGreedyModule, name: str) -> tuple[int, torch.dtype]:
    """The (n, dtype) of ``explore``'s random actions: what its ``Categorical`` spec's ``rand`` draws from."""
    spec = explore.spec
    if isinstance(spec, Composite):  # EGreedyModule keeps its action's spec under its action key
        spec = spec[explore.action_key]
    if not isinstance(spec, Categorical) or spec.mask is not None or spec.shape != torch.Size([]):
        raise ValueError(f"{name} must explore a scalar Categorical action without a mask, got {spec}")
    if getattr(explore, "action_mask_key", None) is not None:
        raise ValueError(f"{name} must not read an action mask")
    return spec.space.n, spec.dtype


def _explored(greedy: torch.Tensor, eps: torch.Tensor, actions: tuple[int, torch.dtype], batch) -> torch.Tensor:
    """``EGreedyModule``'s step on a scalar categorical action: its two draws, in its order."""
    explore = torch.rand(batch) < eps
    n, dtype = actions
    return torch.where(explore, torch.randint(0, n, batch, dtype=dtype), greedy)
