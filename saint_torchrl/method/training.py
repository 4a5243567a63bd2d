"""Builders the recipes compose: envs with reward transforms, DQN agents, replay buffers.

Each function builds one piece from plain arguments so a user can assemble their own
recipe; :func:`saint_torchrl.method.trainer.train` is the whole loop. Trained runs on disk
(checkpoints, policy files, the agents rebuilt from them) are :mod:`saint_torchrl.method.checkpoints`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.highway import SumoHighwayEnv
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
from saint_torchrl.method.rewards import ACCReward, TTCReward, ZhuReward
from saint_torchrl.method.settings import (  # the configs, torch-free (AgentSettings, METHODS, TTC_PERIOD re-exported)
    ABLATION_TTC_THRESHOLD,
    DEFAULT_EFFICIENCY,
    DEFAULT_TTC_READING,
    METHODS,
    PAPER_ALPHA,
    PAPER_BETA,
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
    keep_traffic: bool = False,
    **env_kwargs,
) -> EnvBase:
    """The training env: ``SumoHighwayEnv`` + step counter + the method's rewards + episode sums.

    For several SUMO processes, give a multi-process ``Collector`` one ``make_env``
    per worker with distinct seeds (:func:`~saint_torchrl.method.trainer.train` does).

    Args:
        method: ``"saint"`` (TTCReward + ACCReward), ``"zhu"`` (ZhuReward) or
            ``"ablation_trained"`` (ACCReward alone: its TTC* comes from the policy's constant).
        seed: base seed of the env's episodes.
        alpha: the SAINT R_TTC weights (``TTCReward``'s ``alpha``).
        beta: the SAINT R_ACC weights (``ACCReward``'s ``beta``).
        zhu_threshold: Zhu's fixed TTC* (s).
        ttc_reading: what one FP / FN of R_TTC is (``TTCReward``'s ``reading``; SAINT only).
        efficiency: R_e's reading (``ACCReward``'s ``efficiency``; SAINT only).
        zhu_collision_penalty: ``ZhuReward``'s ``collision_penalty`` (Zhu only).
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
    if method == "saint":
        rewards = [TTCReward(alpha, reading=ttc_reading), ACCReward(beta, efficiency=efficiency)]
        keys = [("ttc", "reward"), ("acc", "reward")]
    elif method == "ablation_trained":
        rewards = [ACCReward(beta, efficiency=efficiency)]
        keys = [("acc", "reward")]
    else:
        rewards = [ZhuReward(zhu_threshold, collision_penalty=zhu_collision_penalty)]
        keys = [("acc", "reward")]
    episode_keys = [(agent, "episode_reward") for agent, _ in keys]
    tail = [] if keep_traffic else [TrafficSummary()]
    env = TransformedEnv(base, Compose(StepCounter(), *rewards, RewardSum(in_keys=keys, out_keys=episode_keys), *tail))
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
        self.optimizer.load_state_dict(state["optimizer"])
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


def _learner(agent: str, n_actions: int, settings: AgentSettings, *, gamma: float, eps_decay: float) -> Learner:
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
    optimizer = torch.optim.Adam(loss.parameters(), lr=settings.lr)
    return Learner(network, actor, explore, loss, target, optimizer)


def make_agents(
    method: str,
    settings: AgentSettings = AgentSettings(),
    *,
    ttc_period: int = TTC_PERIOD,
    zhu_threshold: float = ZHU_TTC_THRESHOLD,
    ablation_threshold: float = ABLATION_TTC_THRESHOLD,
) -> Agents:
    """Both DQN agents of SAINT-ACC (Table 1), or a single ACC agent under a constant TTC*.

    Args:
        method: ``"saint"`` (TTC + ACC agents), ``"zhu"`` or ``"ablation_trained"`` (an
            ACC agent under a fixed TTC*).
        settings: the agents' hyperparameters (Table 1).
        ttc_period: the TTC agent decides every this many ACC decisions.
        zhu_threshold: s, Zhu's fixed TTC*.
        ablation_threshold: s, the fixed TTC* of ``ablation_trained``.
    """
    threshold = held_threshold(method, zhu_threshold=zhu_threshold, ablation_threshold=ablation_threshold)
    acc = _learner("acc", GAP_ACTIONS, settings, gamma=settings.gamma, eps_decay=settings.acc_eps_decay)
    if threshold is not None:
        policy = make_hierarchical_policy(acc.actor, constant_threshold=threshold, acc_explore=acc.explore)
        return Agents({"acc": acc}, policy, GreedyDecision(acc.network, constant_threshold=threshold))
    # one TTC transition spans ttc_period ACC steps: its bootstrap discounts by gamma^K
    ttc = _learner("ttc", TTC_ACTIONS, settings, gamma=settings.gamma**ttc_period, eps_decay=settings.ttc_eps_decay)
    policy = make_hierarchical_policy(
        acc.actor, ttc.actor, acc_explore=acc.explore, ttc_explore=ttc.explore, ttc_period=ttc_period
    )
    # the fused greedy decision is the fast path; holding TTC* needs the composable policy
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
    data: TensorDictBase, period: int, gamma: float = AgentSettings.gamma, extra_keys: tuple = ()
) -> TensorDictBase:
    """The TTC agent's steps from a batch of ACC steps ``[..., T]``, as ``[envs, T / K]``.

    With ``period`` K > 1 the TTC agent acts every K steps, so one of its steps spans K
    ACC steps: the observation and action (and ``extra_keys``, e.g. the action's
    log-probability) at its decision step, the discounted sum of the K TTC rewards (sum
    of gamma^i r_i; its bootstrap discounts by gamma^K), and the next observation and
    done flags of the K-th step. Periods must line up with the batch (``T`` a multiple
    of K, episodes a multiple of K steps). The time dimension is kept (for GAE).
    """
    flat = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)
    keys = ["observation", ("ttc", "action"), *extra_keys]
    if period == 1:
        return flat.select(
            *keys, ("next", "observation"), ("next", "ttc", "reward"), ("next", "done"), ("next", "terminated")
        )
    steps = flat.shape[-1]
    if steps % period:
        raise ValueError(f"frames per batch per env ({steps}) must be a multiple of ttc_period={period}")
    first = flat[:, ::period]
    if not (first.get("step_count").squeeze(-1) % period == 0).all():
        raise ValueError(f"ttc_period={period} does not divide the episode length in decisions")
    out = first.select(*keys).clone()
    grouped = flat.reshape(flat.shape[0], steps // period, period)
    discount = gamma ** torch.arange(period, dtype=torch.float32).unsqueeze(-1)  # [K, 1]
    out.set(("next", "ttc", "reward"), (grouped.get(("next", "ttc", "reward")) * discount).sum(-2))
    last = grouped[..., -1]
    for key in (("next", "observation"), ("next", "done"), ("next", "terminated")):
        out.set(key, last.get(key))
    return out


def ttc_transitions(data: TensorDictBase, period: int, gamma: float = AgentSettings.gamma) -> TensorDictBase:
    """The TTC agent's replay transitions (:func:`ttc_periods`, flat) from a batch of ACC steps."""
    return ttc_periods(data, period, gamma).reshape(-1).select(*TRANSITION_KEYS["ttc"])
