"""Builders the recipes compose: envs with reward transforms, DQN agents, replay buffers.

Each function builds one piece from plain arguments so a user can assemble their own
recipe; :func:`saint_torchrl.method.trainer.train` is the whole loop. Trained runs on disk
(checkpoints, policy files) are :mod:`saint_torchrl.method.checkpoints`, the agents rebuilt from them
:class:`~saint_torchrl.method.policy_file.PolicyFile`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.safety import safety_measure
from saint_torchrl.environment.traffic import TrafficSummary
from saint_torchrl.method.agents import (
    ACC_OBSERVATION_KEY,
    ExponentialEGreedy,
    GreedyDecision,
    make_acc_actor,
    make_hierarchical_policy,
    make_q_network,
    make_ttc_actor,
)
from saint_torchrl.method.cost import CostSettings, EpisodeCost, SafetyCost
from saint_torchrl.method.exploring_decision import ExploringDecision
from saint_torchrl.method.rewards import ACCReward, TTCReward, ZhuReward

# the configs, torch-free (AgentSettings, METHODS, TTC_PERIOD re-exported)
from saint_torchrl.method.training_configs import (
    ABLATION_TTC_THRESHOLD,
    DEFAULT_EFFICIENCY,
    DEFAULT_TTC_READING,
    METHODS,
    PAPER_ALPHA,
    PAPER_BETA,
    THRESHOLD_MEASURES,
    TTC_PERIOD,
    ZHU_COLLISION_PENALTY,
    ZHU_TTC_THRESHOLD,
    AgentSettings,
    held_threshold,
)

__all__ = [
    "METHODS",
    "TTC_PERIOD",
    "AgentSettings",
    "Agents",
    "Learner",
    "assemble_agents",
    "load_optimizer_state",
    "make_adam",
    "make_agents",
    "make_env",
    "make_replay_buffer",
    "ttc_periods",
    "ttc_transitions",
    "TRANSITION_KEYS",
    "HardUpdateWithStatistics",
]

logger = logging.getLogger(__name__)

TRANSITION_KEYS = {
    "ttc": [
        "observation",
        ("ttc", "action"),
        ("next", "observation"),
        ("next", "ttc", "reward"),
        ("next", "done"),
        ("next", "terminated"),
    ],
    "acc": [
        ACC_OBSERVATION_KEY,
        ("acc", "action"),
        ("next", *ACC_OBSERVATION_KEY),
        ("next", "acc", "reward"),
        ("next", "done"),
        ("next", "terminated"),
    ],
}


def make_env(
    method: str,
    *,
    seed: int = 0,
    alpha: tuple[float, float, float] = PAPER_ALPHA,
    beta: tuple[float, float, float] = PAPER_BETA,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ttc_reading: str = DEFAULT_TTC_READING,
    efficiency: str = DEFAULT_EFFICIENCY,
    zhu_collision_penalty: float = ZHU_COLLISION_PENALTY,
    cost: CostSettings | None = CostSettings(),
    keep_traffic: bool = False,
    **env_kwargs,
) -> EnvBase:
    """The training env: ``SumoHighwayEnv`` + step counter + the method's rewards + the cost + episode sums.

    For several SUMO processes, give a multi-process ``Collector`` one ``make_env``
    per worker with distinct seeds (:func:`~saint_torchrl.method.trainer.train` does).

    Args:
        method: ``"saint"`` (TTCReward + ACCReward), ``"zhu"`` (ZhuReward),
            ``"ablation_trained"`` (ACCReward alone: its TTC* comes from the policy's constant) or
            ``"saint_drac"`` (SAINT-ACC's rewards with DRAC the threshold agent's measure:
            its grid, 0 to 10 m/s^2 in steps of 0.5, is TTC*'s, so the policy's action and
            ``("ttc", "threshold")`` read as DRAC* in m/s^2).
        seed: base seed of the env's episodes.
        alpha: the SAINT R_TTC weights (``TTCReward``'s ``alpha``).
        beta: the SAINT R_ACC weights (``ACCReward``'s ``beta``).
        zhu_threshold: Zhu's fixed TTC* (s).
        ttc_reading: what one FP / FN of R_TTC is (``TTCReward``'s ``reading``; SAINT only).
        efficiency: R_e's reading (``ACCReward``'s ``efficiency``; SAINT only).
        zhu_collision_penalty: ``ZhuReward``'s ``collision_penalty`` (Zhu only).
        cost: the cost channel (:class:`~saint_torchrl.method.cost.SafetyCost`: ``"cost"`` and its
            episode sum ``"episode_cost"``, TorchRL's Safety-Gymnasium keys); ``None``: none.
        keep_traffic: keep the per-vehicle ``traffic`` tensors after the rewards (for
            metrics that need them, e.g. near-collision events). By default only the
            per-decision scalars remain (:class:`~saint_torchrl.environment.traffic.TrafficSummary`),
            so collectors, pipes and replay buffers never carry the 206 KiB a decision.
        **env_kwargs: passed to :class:`SumoHighwayEnv` (scenario, penetration_rate, ...).

    Examples:
        >>> env = make_env("zhu", seed=1, episode_length=30)
        >>> env.rollout(2)["next", "acc", "reward"].shape
        torch.Size([2, 1])
        >>> env.close()
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    base = SumoHighwayEnv(**env_kwargs)  # validates every argument; starts no SUMO yet
    if method in THRESHOLD_MEASURES:  # SAINT-ACC's two agents, thresholding TTC or another measure
        measure = safety_measure(THRESHOLD_MEASURES[method])
        rewards = [
            TTCReward(alpha, reading=ttc_reading, measure=measure),
            ACCReward(beta, efficiency=efficiency, measure=measure),
        ]
        keys = [("ttc", "reward"), ("acc", "reward")]
    elif method == "ablation_trained":
        rewards = [ACCReward(beta, efficiency=efficiency)]
        keys = [("acc", "reward")]
    else:
        rewards = [ZhuReward(zhu_threshold, collision_penalty=zhu_collision_penalty)]
        keys = [("acc", "reward")]
    episode_keys = [(agent, "episode_reward") for agent, _ in keys]
    costs = [] if cost is None else [SafetyCost.from_settings(cost), EpisodeCost()]
    tail = [] if keep_traffic else [TrafficSummary()]
    sums = RewardSum(in_keys=keys, out_keys=episode_keys)
    env = TransformedEnv(base, Compose(StepCounter(), *rewards, sums, *costs, *tail))
    env.set_seed(seed)
    env.observation_spec  # noqa: B018 (builds the specs: a misordered transform fails here, not at its first step)
    return env


@dataclasses.dataclass
class Learner:
    """One DQN agent: its Q-network, actor, exploration, loss, target updater and optimiser.

    Examples:
        >>> learner = make_agents("zhu")["acc"]
        >>> type(learner.loss).__name__, float(learner.explore.eps)
        ('DQNLoss', 1.0)
    """

    network: torch.nn.Module
    actor: QValueActor
    explore: ExponentialEGreedy
    loss: DQNLoss
    target: HardUpdate
    optimizer: torch.optim.Optimizer

    def state_dict(self) -> dict:
        """Everything that changes while training (the actor's weights live in the loss)."""
        return {
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "eps": self.explore.eps.clone(),
            "target_counter": self.target.counter,
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        load_optimizer_state(self.optimizer, state["optimizer"])
        self.explore.eps.copy_(state["eps"])
        self.target.counter = state["target_counter"]


class Agents(Mapping[str, Learner]):
    """The learners of a method by agent name (``"ttc"``, ``"acc"``; Zhu has ``"acc"`` only),
    with the exploring ``policy`` that collects and the ``greedy_policy`` that evaluates.

    Examples:
        >>> agents = make_agents("saint")
        >>> sorted(agents), type(agents.greedy_policy).__name__
        (['acc', 'ttc'], 'GreedyDecision')
    """

    def __init__(self, learners: dict[str, Learner], policy: torch.nn.Module, greedy_policy: torch.nn.Module):
        self.learners = dict(learners)
        self.policy = policy
        self.greedy_policy = greedy_policy

    def __getitem__(self, name: str) -> Learner:
        return self.learners[name]

    def __iter__(self):
        return iter(self.learners)

    def __len__(self) -> int:
        return len(self.learners)

    def state_dict(self) -> dict:
        return {name: learner.state_dict() for name, learner in self.learners.items()}

    def load_state_dict(self, state: dict) -> None:
        for name, learner in self.learners.items():
            learner.load_state_dict(state[name])


class HardUpdateWithStatistics(HardUpdate):
    """``HardUpdate`` that also copies buffers, i.e. the input batch-norm's running statistics.

    TorchRL's updaters copy trainable parameters only; the target network's
    normalisation must follow the online network's, as a Keras ``set_weights`` copy does.
    """

    def step(self) -> None:
        copy = self._copy_due
        super().step()
        if copy:
            for source_name, target_name in zip(self._source_names, self._target_names):
                source, target = getattr(self.loss_module, source_name), getattr(self.loss_module, target_name)
                for key, value in source.items(True, True):
                    if not value.requires_grad:
                        target.get(key).data.copy_(value.data)


def _learner(
    agent: str, n_actions: int, settings: AgentSettings, *, gamma: float, eps_decay: float, fused: bool = False
) -> Learner:
    """One agent's DQN learner; ``gamma`` and ``eps_decay`` are the agent's own (the TTC agent's differ)."""
    network = make_q_network(n_actions, hidden=settings.hidden)
    actor = make_acc_actor(network) if agent == "acc" else make_ttc_actor(network)
    explore = ExponentialEGreedy(
        Categorical(n_actions), settings.eps_init, settings.eps_end, eps_decay, action_key=(agent, "action")
    )
    loss = DQNLoss(actor, loss_function="l2", delay_value=True, action_space="categorical")
    loss.set_keys(
        action=(agent, "action"),
        action_value=(agent, "action_value"),
        value=(agent, "chosen_action_value"),
        reward=(agent, "reward"),
        priority=(agent, "td_error"),
        done="done",
        terminated="terminated",
    )
    loss.make_value_estimator(gamma=gamma)
    # counted in episodes: the training loop calls step() once per finished episode
    target = HardUpdateWithStatistics(loss, value_network_update_interval=settings.target_update_episodes)
    optimizer = make_adam(loss.parameters(), settings.lr, fused=fused)
    return Learner(network, actor, explore, loss, target, optimizer)


def load_optimizer_state(optimizer: torch.optim.Optimizer, state: dict) -> None:
    """``optimizer.load_state_dict(state)``, keeping the implementation the optimiser was built with.

    A saved state carries its param groups' ``foreach`` and ``fused`` flags, and torch restores
    them with the rest: a run resumed from a checkpoint written before :func:`make_adam` chose
    foreach (the same arithmetic) would go on with the single-tensor loop. The implementation is
    this run's (its config's ``fused_adam``; a resumed run cannot change it).
    """
    optimizer.load_state_dict(state)
    for group in optimizer.param_groups:
        for flag in ("foreach", "fused"):
            group[flag] = optimizer.defaults[flag]


def make_adam(parameters, lr: float, *, fused: bool = False) -> torch.optim.Adam:
    """A learner's Adam: the multi-tensor (foreach) implementation, or the fused one when ``fused``.

    On a CPU, torch's default is the single-tensor loop; its foreach implementation runs the
    same per-tensor kernels in one call (the same arithmetic, bit for bit, with a tenth of the
    Python dispatch), and on CUDA foreach is already the default. The fused kernel is faster
    still but computes the update in another order (not the same bits): an option, off by default.
    """
    if fused:
        return torch.optim.Adam(parameters, lr=lr, fused=True)
    return torch.optim.Adam(parameters, lr=lr, foreach=True)


def make_agents(
    method: str,
    settings: AgentSettings = AgentSettings(),
    *,
    ttc_period: int = TTC_PERIOD,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ablation_threshold: float = ABLATION_TTC_THRESHOLD,
    fused_adam: bool = False,
) -> Agents:
    """Both DQN agents of SAINT-ACC (Table 1), or a single ACC agent under a constant TTC*.

    Args:
        method: ``"saint"`` (TTC + ACC agents), ``"zhu"`` or ``"ablation_trained"`` (an
            ACC agent under a fixed TTC*).
        settings: the agents' hyperparameters (Table 1).
        ttc_period: the TTC agent decides every this many ACC decisions.
        zhu_threshold: s, Zhu's fixed TTC*.
        ablation_threshold: s, the fixed TTC* of ``ablation_trained``.
        fused_adam: the optimisers' fused Adam kernel (:func:`make_adam`; not the same bits).
    """

    def learner(agent: str, gamma: float) -> Learner:
        n_actions, eps_decay = (
            (GAP_ACTIONS, settings.acc_eps_decay) if agent == "acc" else (TTC_ACTIONS, settings.ttc_eps_decay)
        )
        return _learner(agent, n_actions, settings, gamma=gamma, eps_decay=eps_decay, fused=fused_adam)

    return assemble_agents(
        method,
        learner,
        gamma=settings.gamma,
        ttc_period=ttc_period,
        zhu_threshold=zhu_threshold,
        ablation_threshold=ablation_threshold,
    )


def assemble_agents(
    method: str,
    learner: Callable[[str, float], Any],
    *,
    gamma: float,
    ttc_period: int = TTC_PERIOD,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ablation_threshold: float = ABLATION_TTC_THRESHOLD,
) -> Agents:
    """A method's agents from one algorithm's learners: SAINT-ACC's TTC agent over its ACC agent, or that alone.

    The one assembly of the hierarchy for every algorithm (:func:`make_agents`' DQN,
    :func:`~saint_torchrl.method.ppo.make_ppo_agents`' PPO): the ACC agent under the method's
    constant TTC* (Zhu, ``ablation_trained``), or SAINT-ACC's TTC agent above it deciding every
    ``ttc_period`` ACC decisions; the exploring policy that collects (for learners that explore
    by e-greedy, DQN's, :class:`~saint_torchrl.method.exploring_decision.ExploringDecision`: the
    composable policy's decision and random draws, fused; otherwise the composable policy of
    :func:`~saint_torchrl.method.agents.make_hierarchical_policy`), and the greedy one that
    evaluates (:class:`~saint_torchrl.method.agents.GreedyDecision`, the fused fast path; holding
    TTC* for ``ttc_period > 1`` needs the composable policy, without its exploration).

    Args:
        method: ``"saint"`` or ``"saint_drac"`` (TTC + ACC agents), ``"zhu"`` or ``"ablation_trained"``
            (an ACC agent under a fixed TTC*).
        learner: ``learner(agent, gamma)`` builds agent ``"acc"`` or ``"ttc"``'s learner with that
            discount: one with an ``actor`` (the policy's), its ``network`` (action values or
            logits: the greedy action is their argmax) and, where it explores by e-greedy, an
            ``explore`` module (PPO's actors sample instead). The ACC agent is built first: the
            order the learners draw their initial weights and update in.
        gamma: the ACC agent's discount; the TTC agent's, one step spanning ``ttc_period`` ACC
            steps, is ``gamma ** ttc_period``.
        ttc_period: the TTC agent decides every this many ACC decisions.
        zhu_threshold: s, Zhu's fixed TTC*.
        ablation_threshold: s, the fixed TTC* of ``ablation_trained``.

    Examples:
        >>> dqn = make_agents("saint")  # its learners, held every third decision below
        >>> agents = assemble_agents("saint", lambda agent, gamma: dqn[agent], gamma=0.99, ttc_period=3)
        >>> sorted(agents), type(agents.greedy_policy).__name__
        (['acc', 'ttc'], 'TensorDictSequential')
    """
    threshold = held_threshold(method, zhu_threshold=zhu_threshold, ablation_threshold=ablation_threshold)
    acc = learner("acc", gamma)
    acc_explore = getattr(acc, "explore", None)
    if threshold is not None:
        if isinstance(acc_explore, EGreedyModule):  # DQN: the fused decision, the composable one's bits
            policy = ExploringDecision(acc.network, acc_explore, constant_threshold=threshold)
        else:
            policy = make_hierarchical_policy(acc.actor, constant_threshold=threshold, acc_explore=acc_explore)
        return Agents({"acc": acc}, policy, GreedyDecision(acc.network, constant_threshold=threshold))
    # one TTC step spans ttc_period ACC steps: its bootstrap discounts by gamma^K
    ttc = learner("ttc", gamma**ttc_period)
    ttc_explore = getattr(ttc, "explore", None)
    if isinstance(acc_explore, EGreedyModule) and isinstance(ttc_explore, EGreedyModule):
        policy = ExploringDecision(acc.network, acc_explore, ttc.network, ttc_explore, ttc_period=ttc_period)
    else:
        policy = make_hierarchical_policy(
            acc.actor, ttc.actor, acc_explore=acc_explore, ttc_explore=ttc_explore, ttc_period=ttc_period
        )
    greedy = (
        GreedyDecision(acc.network, ttc.network)
        if ttc_period == 1
        else make_hierarchical_policy(acc.actor, ttc.actor, ttc_period=ttc_period)
    )
    # "acc" first: the order the learners update in, and so draw their replay samples
    return Agents({"acc": acc, "ttc": ttc}, policy, greedy)


def make_replay_buffer(
    size: int = AgentSettings.buffer_size, batch_size: int = AgentSettings.batch_size
) -> TensorDictReplayBuffer:
    """An agent's replay buffer, uniform sampling (Table 1: 100k transitions, batches of 64)."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size), batch_size=batch_size)


def ttc_periods(
    data: TensorDictBase,
    period: int,
    gamma: float = AgentSettings.gamma,
    extra_keys: tuple = (),
    extra_rewards: tuple = (),
) -> TensorDictBase:
    """The TTC agent's steps from a batch of ACC steps ``[..., T]``, as ``[envs, T / K]``.

    With ``period`` K > 1 the TTC agent acts every K steps, so one of its steps spans K
    ACC steps: the observation and action (and ``extra_keys``, e.g. the action's
    log-probability) at its decision step, the discounted sum of the K TTC rewards (sum
    of gamma^i r_i; its bootstrap discounts by gamma^K; ``extra_rewards``, further
    ``("next", ...)`` entries such as a cost, likewise), and the next observation and
    done flags of the K-th step. Periods must line up with the batch (``T`` a multiple
    of K, episodes a multiple of K steps). The time dimension is kept (for GAE).
    """
    flat = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)
    keys = ["observation", ("ttc", "action"), *extra_keys]
    rewards = (("next", "ttc", "reward"), *extra_rewards)
    if period == 1:
        return flat.select(*keys, ("next", "observation"), *rewards, ("next", "done"), ("next", "terminated"))
    steps = flat.shape[-1]
    if steps % period:
        raise ValueError(f"frames per batch per env ({steps}) must be a multiple of ttc_period={period}")
    first = flat[:, ::period]
    if not (first.get("step_count").squeeze(-1) % period == 0).all():
        raise ValueError(f"ttc_period={period} does not divide the episode length in decisions")
    out = first.select(*keys).clone()
    grouped = flat.reshape(flat.shape[0], steps // period, period)
    discount = gamma ** torch.arange(period, dtype=torch.float32)  # [K]
    for key in rewards:  # [envs, T / K, K, ...]: the period's axis is the grouped batch's last
        value = grouped.get(key)
        trailing = value.ndim - grouped.ndim
        out.set(key, (value * discount.reshape(period, *[1] * trailing).to(value.dtype)).sum(grouped.ndim - 1))
    last = grouped[..., -1]
    for key in (("next", "observation"), ("next", "done"), ("next", "terminated")):
        out.set(key, last.get(key))
    return out


def ttc_transitions(data: TensorDictBase, period: int, gamma: float = AgentSettings.gamma) -> TensorDictBase:
    """The TTC agent's replay transitions (:func:`ttc_periods`, flat) from a batch of ACC steps."""
    return ttc_periods(data, period, gamma).reshape(-1).select(*TRANSITION_KEYS["ttc"])
