"""IPPO and MAPPO learners for the multi-agent env: ``MultiAgentMLP``, TorchRL's ``ClipPPOLoss`` and ``GAE``, masked.

One policy for every slot (parameters shared: the vehicles are alike), reading the slot's own
observation; the critic reads the slot's own observation (IPPO) or every slot's (MAPPO's
centralised critic, ``MultiAgentMLP(centralised=True)``). TorchRL's PPO loss and GAE apply no
mask themselves, so here:

* **GAE** runs along time per slot on the group's keys. A slot without a vehicle reads done,
  so no advantage crosses into a decision the slot acted at from one it did not, and a vehicle
  that left is terminated (no bootstrap from its zero observation).
* **The loss** runs with ``reduction="none"`` and is averaged over the (decision, slot) entries
  whose slot acted, ``("agents", "mask")`` at the decision: the others contribute nothing to
  the gradient (tested), and advantages are normalised over the acting entries only.
* **Only the acting entries are computed** (:func:`acting_loss`): the policy, and IPPO's
  critic, run on the acting (decision, slot) rows alone (:class:`SharedRows`); MAPPO's
  centralised critic reads whole decisions. At 20 % penetration about 25 of 512 slots act,
  so this is most of an update's cost. :func:`masked_loss`, every slot computed and the
  idle ones zeroed, is its reference (equal to rounding, tested).

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> learner = make_marl_learner("mappo", 8)
    >>> td = TensorDict({"agents": TensorDict({"observation": torch.zeros(8, 21)}, [8])}, [])
    >>> learner.actor(td)["agents", "action"].shape
    torch.Size([8])
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import cast

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss

from saint_torchrl.environment.actions import GAP_ACTIONS
from saint_torchrl.environment.agent_features import AGENT_OBSERVATION_SIZE
from saint_torchrl.method.marl_settings import MARL_ALGORITHMS, MARL_METHODS
from saint_torchrl.method.training import Agents, load_optimizer_state, make_adam
from saint_torchrl.method.training_configs import PPOSettings

__all__ = [
    "MARL_ALGORITHMS",
    "MARLLearner",
    "MultiAgentGreedy",
    "SharedRows",
    "acting_loss",
    "make_ippo_agents",
    "make_mappo_agents",
    "make_marl_agents",
    "make_marl_learner",
    "marl_ppo_update",
    "masked_advantages",
    "masked_loss",
]
AGENTS = "agents"
LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")


@dataclasses.dataclass
class MARLLearner:
    """The agents' shared policy and value networks, the loss over them, and the optimiser."""

    algorithm: str
    actor: ProbabilisticActor
    critic: ValueOperator
    loss: ClipPPOLoss
    optimizer: torch.optim.Optimizer
    network: nn.Module  # the policy's MultiAgentMLP inside ``actor`` (the greedy decision's logits)
    critic_coef: float = 1.0  # the value loss's weight (the loss's forward leaves the critic out: acting_loss)

    def state_dict(self) -> dict:
        return {"algorithm": self.algorithm, "loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        if state.get("algorithm") != self.algorithm:
            raise ValueError(f"the state is of a {state.get('algorithm')!r} learner, this one is {self.algorithm!r}")
        # a checkpoint from before the value loss was weighted apart and SharedRows wrapped the networks
        loss_state = {key: value for key, value in state["loss"].items() if key != "critic_coeff"}
        wrapped = ["actor_network_params.module.0.module."]
        if self.algorithm == "ippo":
            wrapped.append("critic_network_params.module.")
        self.loss.load_state_dict(_into_shared_rows(loss_state, wrapped))
        load_optimizer_state(self.optimizer, state["optimizer"])


def _into_shared_rows(state: Mapping, prefixes: Sequence[str]) -> dict:
    """``state`` with the keys under ``prefixes`` that predate :class:`SharedRows` moved into its ``network``."""
    moved = {}
    for key, value in state.items():
        for prefix in prefixes:
            if key.startswith(prefix + "params."):
                key = prefix + "network." + key[len(prefix) :]
        moved[key] = value
    return moved


def _shared_rows_keys(module, state_dict, prefix, *_) -> None:
    """``load_state_dict`` pre-hook: a policy file written before :class:`SharedRows` wrapped its network loads."""
    for key, value in _into_shared_rows(state_dict, [prefix]).items():
        if key not in state_dict:
            state_dict[key] = value
            del state_dict[prefix + key[len(prefix + "network.") :]]


def _network(outputs: int, agents: int, hidden: int, *, centralised: bool) -> MultiAgentMLP:
    return MultiAgentMLP(
        n_agent_inputs=AGENT_OBSERVATION_SIZE,
        n_agent_outputs=outputs,
        n_agents=agents,
        centralised=centralised,
        share_params=True,
        depth=2,
        num_cells=hidden,
        activation_class=nn.Tanh,
    )


class SharedRows(nn.Module):
    """A shared-parameter, decentralised ``MultiAgentMLP`` applied to rows of any leading shape.

    ``MultiAgentMLP`` insists that the dimension before the features is its ``n_agents``. With
    shared parameters and no centralised input each slot's output depends on its own row
    alone, so rows from several decisions (a minibatch's acting entries) are packed ``n_agents``
    to a group, the last group padded with zeros, and read back in order. An input shaped
    ``[..., n_agents, features]`` (the env's, the collector's) is passed through as it is.

    Args:
        network: a ``MultiAgentMLP`` with ``share_params=True`` and ``centralized=False``.

    Examples:
        >>> import torch
        >>> from torchrl.modules import MultiAgentMLP
        >>> mlp = MultiAgentMLP(3, 2, n_agents=4, centralized=False, share_params=True, depth=1, num_cells=8)
        >>> rows = SharedRows(mlp)
        >>> x = torch.randn(6, 3)  # six rows, not a multiple of the four slots
        >>> rows(x).shape
        torch.Size([6, 2])
        >>> torch.allclose(rows(x)[4:], mlp(torch.cat([x[4:], torch.zeros(2, 3)]))[:2])
        True
    """

    def __init__(self, network: MultiAgentMLP):
        if network.centralized or not network.share_params:
            raise ValueError("SharedRows needs a MultiAgentMLP with share_params=True and centralized=False")
        super().__init__()
        self.network = network
        self.register_load_state_dict_pre_hook(_shared_rows_keys)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        slots, features = self.network.n_agents, inputs.shape[-1]
        if inputs.dim() >= 2 and inputs.shape[-2] == slots:
            return self.network(inputs)
        rows = inputs.reshape(-1, features)
        count = rows.shape[0]
        padding = (-count) % slots
        if padding:
            rows = torch.cat([rows, rows.new_zeros(padding, features)])
        outputs = self.network(rows.reshape(-1, slots, features))
        return outputs.reshape(-1, outputs.shape[-1])[:count].reshape(*inputs.shape[:-1], outputs.shape[-1])


def make_marl_learner(
    algorithm: str, max_agents: int, settings: PPOSettings = PPOSettings(), *, fused_adam: bool = False
) -> MARLLearner:
    """An IPPO or MAPPO learner for a ``MultiAgentHighwayEnv`` of ``max_agents`` slots.

    Args:
        algorithm: ``"ippo"`` (each slot's critic reads its own observation) or ``"mappo"``
            (a centralised critic: every slot's).
        max_agents: the env's slots N.
        settings: the PPO hyperparameters (networks, GAE, the clipped loss, its updates).
        fused_adam: the optimiser's fused Adam kernel.
    """
    if algorithm not in MARL_ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(MARL_ALGORITHMS)}, got {algorithm!r}")
    if isinstance(max_agents, bool) or not isinstance(max_agents, int) or max_agents < 1:
        raise ValueError(f"max_agents must be an integer >= 1, got {max_agents!r}")
    settings.validate()
    policy = _network(GAP_ACTIONS, max_agents, settings.hidden, centralised=False)
    logits = TensorDictModule(SharedRows(policy), in_keys=[(AGENTS, "observation")], out_keys=[(AGENTS, "logits")])
    actor = ProbabilisticActor(
        logits,
        in_keys={"logits": (AGENTS, "logits")},
        out_keys=[(AGENTS, "action")],
        distribution_class=Categorical,
        return_log_prob=True,
        log_prob_key=(AGENTS, "action_log_prob"),
    )
    value = _network(1, max_agents, settings.hidden, centralised=algorithm == "mappo")
    critic_module = value if algorithm == "mappo" else SharedRows(value)  # a centralised critic reads whole decisions
    critic = ValueOperator(critic_module, in_keys=[(AGENTS, "observation")], out_keys=[(AGENTS, "state_value")])
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=settings.clip_epsilon,
        entropy_coeff=settings.entropy_coef,
        critic_coeff=0,  # the value loss apart (loss_critic): MAPPO's reads whole decisions, the rest acting rows
        normalize_advantage=False,  # over the acting entries only: masked_advantages
        reduction="none",  # reduced over the acting entries only: masked_loss
    )
    loss.set_keys(
        action=(AGENTS, "action"),
        sample_log_prob=(AGENTS, "action_log_prob"),
        value=(AGENTS, "state_value"),
        advantage=(AGENTS, "advantage"),
        value_target=(AGENTS, "value_target"),
        reward=(AGENTS, "reward"),
        done=(AGENTS, "done"),
        terminated=(AGENTS, "terminated"),
    )
    loss.make_value_estimator(gamma=settings.gamma, lmbda=settings.lmbda)
    optimizer = make_adam(loss.parameters(), settings.lr, fused=fused_adam)
    return MARLLearner(algorithm, actor, critic, loss, optimizer, policy, settings.critic_coef)


def _acting(batch: TensorDictBase, like: torch.Tensor) -> torch.Tensor:
    """``("agents", "mask")`` at the decision, shaped to broadcast against ``like`` ([..., N] or [..., N, 1])."""
    mask = batch.get((AGENTS, "mask"))
    return mask.reshape(*mask.shape, *([1] * (like.dim() - mask.dim())))


def masked_advantages(learner: MARLLearner, batch: TensorDictBase) -> None:
    """GAE along ``batch``'s last (time) dimension, then advantages normalised over the acting entries, 0 elsewhere."""
    with torch.no_grad():
        learner.loss.value_estimator(
            batch, params=learner.loss.critic_network_params, target_params=learner.loss.target_critic_network_params
        )
        advantage = batch.get((AGENTS, "advantage"))
        acting = _acting(batch, advantage).expand_as(advantage)
        chosen = advantage[acting]
        if chosen.numel() > 1:
            normalised = (advantage - chosen.mean()) / chosen.std().clamp(min=1e-6)
        else:
            normalised = advantage - chosen.mean() if chosen.numel() else advantage
        batch.set((AGENTS, "advantage"), torch.where(acting, normalised, torch.zeros_like(advantage)))


def _acting_mean(batch: TensorDictBase, term: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
    acting = _acting(batch, term).expand_as(term)
    return torch.where(acting, term, torch.zeros_like(term)).sum() / count


def _value_loss(learner: MARLLearner, batch: TensorDictBase) -> torch.Tensor:
    """The critic's loss per entry, weighted by ``critic_coef`` (the loss's forward leaves it out)."""
    return learner.critic_coef * cast(torch.Tensor, learner.loss.loss_critic(batch)[0])


def masked_loss(learner: MARLLearner, batch: TensorDictBase) -> dict[str, torch.Tensor]:
    """The loss terms, each averaged over the entries whose slot acted (nothing else reaches the gradient).

    Every slot of every decision is computed and the idle ones zeroed: the reference of
    :func:`acting_loss`, which computes the acting entries only.
    """
    terms = learner.loss(batch)
    mask = batch.get((AGENTS, "mask"))
    count = mask.sum().clamp(min=1)
    critic = _value_loss(learner, batch)
    return {
        "loss_objective": _acting_mean(batch, terms.get("loss_objective"), count),
        "loss_critic": _acting_mean(batch, critic, count),
        "loss_entropy": _acting_mean(batch, terms.get("loss_entropy"), count),
    }


def acting_loss(learner: MARLLearner, batch: TensorDictBase) -> dict[str, torch.Tensor]:
    """:func:`masked_loss`'s terms, computed on the acting (decision, slot) entries only.

    The clipped objective and the entropy (and IPPO's value loss) run on the acting rows,
    ``batch["agents"][mask]``; MAPPO's centralised critic reads every slot of the minibatch's
    decisions, and its value loss is averaged over the acting entries. Equal to
    :func:`masked_loss` up to floating-point rounding (the sums run over fewer terms).
    """
    mask = batch.get((AGENTS, "mask"))
    count = mask.sum().clamp(min=1)
    if not mask.any():  # TorchRL's loss cannot reduce nothing: zeros on every parameter, as masked_loss's
        zero = torch.stack([parameter.sum() for parameter in learner.loss.parameters()]).sum() * 0.0
        return dict.fromkeys(LOSS_TERMS, zero)
    rows = batch.get(AGENTS)[mask]
    acting = TensorDict({AGENTS: rows}, batch_size=rows.batch_size)
    terms = learner.loss(acting)
    if learner.algorithm == "mappo":
        critic = _acting_mean(batch, _value_loss(learner, batch), count)
    else:
        critic = _value_loss(learner, acting).sum() / count
    return {
        "loss_objective": terms.get("loss_objective").sum() / count,
        "loss_critic": critic,
        "loss_entropy": terms.get("loss_entropy").sum() / count,
    }


def marl_ppo_update(learner: MARLLearner, batch: TensorDictBase, settings: PPOSettings) -> dict[str, float]:
    """GAE along ``batch``'s last (time) dimension, then ``settings.epochs`` passes of shuffled minibatches.

    A minibatch holds whole decisions (every slot of each: the centralised critic reads them
    together). Returns the mean ``loss``, ``loss_critic`` and ``entropy`` over the updates.
    """
    masked_advantages(learner, batch)
    flat = batch.reshape(-1)
    parameters = list(learner.loss.parameters())
    logged: list[torch.Tensor] = []
    for _ in range(settings.epochs):
        for indices in torch.randperm(flat.numel()).split(settings.minibatch_size):
            terms = acting_loss(learner, flat[indices])
            loss = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
            learner.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(parameters, settings.max_grad_norm)
            learner.optimizer.step()
            logged.append(torch.stack([terms[key].detach() for key in LOSS_TERMS]))
    means = torch.stack(logged).mean(0).tolist()
    sums = dict(zip(LOSS_TERMS, means))
    entropy = -sums["loss_entropy"] / settings.entropy_coef if settings.entropy_coef else float("nan")
    return {"loss": sum(means), "loss_critic": sums["loss_critic"], "entropy": entropy}


class MultiAgentGreedy(nn.Module):
    """Every slot's most likely gap: the greedy decision of a shared multi-agent policy (it evaluates so).

    Reads ``("agents", "observation")`` [..., N, 21] and writes ``("agents", "action")`` [..., N],
    the argmax of the policy's logits (the mode of its categorical). ``max_agents`` is the group
    size N it was trained on: the env it plays on has as many slots
    (:func:`~saint_torchrl.reproduction.evaluation.policy_env`).

    Args:
        network: the policy's ``MultiAgentMLP`` (observation -> 25 logits per slot).
        max_agents: its number of slots N.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> agents = make_marl_agents("ippo", "saint", max_agents=4)
        >>> td = TensorDict({("agents", "observation"): torch.zeros(4, 21)})
        >>> agents.greedy_policy(td)["agents", "action"].shape, agents.greedy_policy.max_agents
        (torch.Size([4]), 4)
    """

    def __init__(self, network: nn.Module, max_agents: int):
        super().__init__()
        self.network = network
        self.max_agents = max_agents

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        logits = self.network(tensordict.get((AGENTS, "observation")))
        tensordict.set((AGENTS, "action"), logits.argmax(-1))
        return tensordict


def make_marl_agents(
    algorithm: str,
    method: str = "saint",
    settings: PPOSettings = PPOSettings(),
    *,
    max_agents: int,
    fused_adam: bool = False,
    **hierarchy,
) -> Agents:
    """An IPPO or MAPPO learner as a run's agents: ``"agents"``, its sampling actor and :class:`MultiAgentGreedy`.

    Args:
        algorithm: ``"ippo"`` or ``"mappo"``.
        method: the per-agent reward it learns from, ``"saint"`` or ``"zhu"`` (the networks are the same).
        settings: the PPO hyperparameters.
        max_agents: the env's slots N.
        fused_adam: the optimiser's fused Adam kernel.
        **hierarchy: the single-agent methods' ``ttc_period``, ``zhu_threshold`` and
            ``ablation_threshold`` (how ``load_agents`` calls every builder): no TTC agent here.
    """
    if method not in MARL_METHODS:
        raise ValueError(f"method must be one of {', '.join(MARL_METHODS)} for the multi-agent env, got {method!r}")
    learner = make_marl_learner(algorithm, max_agents, settings, fused_adam=fused_adam)
    greedy = MultiAgentGreedy(learner.network, max_agents)
    return Agents({AGENTS: learner}, learner.actor, greedy)  # pyright: ignore[reportArgumentType]


def make_ippo_agents(method: str, settings: PPOSettings = PPOSettings(), **options) -> Agents:
    """:func:`make_marl_agents` of IPPO (``load_agents`` rebuilds an ``"ippo"`` run with it)."""
    return make_marl_agents("ippo", method, settings, **options)


def make_mappo_agents(method: str, settings: PPOSettings = PPOSettings(), **options) -> Agents:
    """:func:`make_marl_agents` of MAPPO (``load_agents`` rebuilds a ``"mappo"`` run with it)."""
    return make_marl_agents("mappo", method, settings, **options)
