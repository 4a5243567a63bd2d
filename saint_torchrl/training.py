"""Builders the recipes compose: envs with reward transforms, DQN agents, buffers, checkpoints.

Each function builds one piece from plain arguments so a user can assemble their own
recipe; ``recipes/saint_acc.py`` shows the whole loop.
"""
from __future__ import annotations

import dataclasses
import logging
import os
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, TransformedEnv
from torchrl.objectives import DQNLoss, HardUpdate

from saint_torchrl.agents import (
    ACC_OBSERVATION_KEY, ExponentialEGreedy, GreedyDecision, make_acc_actor, make_hierarchical_policy, make_q_network,
    make_ttc_actor,
)
from saint_torchrl.env import GAP_ACTIONS, TTC_ACTIONS, SumoHighwayEnv
from saint_torchrl.transforms import ACCReward, TTCReward, ZhuReward

__all__ = [
    "METHODS", "Agents", "make_agents", "make_env", "make_replay_buffer", "save_checkpoint", "load_checkpoint",
    "ttc_transitions", "TRANSITION_KEYS", "load_agents", "load_greedy_policy", "policy_state", "HardUpdateWithStatistics",
]

logger = logging.getLogger(__name__)

METHODS = ("saint", "zhu")
TRANSITION_KEYS = {
    "ttc": ["observation", ("ttc", "action"), ("next", "observation"), ("next", "ttc", "reward"),
            ("next", "done"), ("next", "terminated")],
    "acc": [ACC_OBSERVATION_KEY, ("acc", "action"), ("next", *ACC_OBSERVATION_KEY), ("next", "acc", "reward"),
            ("next", "done"), ("next", "terminated")],
}


def make_env(method: str, *, seed: int = 0, alpha=(1.0, 2.0, 10.0), beta=(1.0, 1.0, 1.0),
             zhu_threshold: float = 4.0, **env_kwargs) -> EnvBase:
    """The training env: ``SumoHighwayEnv`` + step counter + the method's rewards + episode sums.

    For several SUMO processes, give a multi-process ``Collector`` one ``make_env``
    per worker with distinct seeds (``recipes/saint_acc.py`` does).

    Args:
        method: ``"saint"`` (TTCReward + ACCReward) or ``"zhu"`` (ZhuReward).
        seed: base seed of the env's episodes.
        alpha, beta: the SAINT reward weights.
        zhu_threshold: Zhu's fixed TTC* (s).
        **env_kwargs: passed to :class:`SumoHighwayEnv` (scenario, penetration_rate, ...).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    base = SumoHighwayEnv(**env_kwargs)  # validates every argument; starts no SUMO yet
    interval = env_kwargs.get("decision_interval", 1.0)
    if method == "saint":
        rewards = [TTCReward(alpha), ACCReward(beta, decision_interval=interval)]
        keys = [("ttc", "reward"), ("acc", "reward")]
    else:
        rewards = [ZhuReward(zhu_threshold, decision_interval=interval)]
        keys = [("acc", "reward")]
    episode_keys = [(agent, "episode_reward") for agent, _ in keys]
    env = TransformedEnv(base, Compose(StepCounter(), *rewards, RewardSum(in_keys=keys, out_keys=episode_keys)))
    env.set_seed(seed)
    return env


@dataclasses.dataclass
class Agents:
    """Everything that learns: actors, exploration, losses, target updaters, optimisers.

    ``ttc`` entries are ``None`` for Zhu (constant TTC*).
    """

    policy: torch.nn.Module
    greedy_policy: torch.nn.Module
    acc_actor: torch.nn.Module
    acc_explore: ExponentialEGreedy
    acc_loss: DQNLoss
    acc_target: HardUpdate
    acc_optimizer: torch.optim.Optimizer
    ttc_actor: torch.nn.Module | None = None
    ttc_explore: ExponentialEGreedy | None = None
    ttc_loss: DQNLoss | None = None
    ttc_target: HardUpdate | None = None
    ttc_optimizer: torch.optim.Optimizer | None = None

    def learners(self) -> dict[str, tuple]:
        """agent name -> (loss, optimizer, target updater, explore)."""
        out = {"acc": (self.acc_loss, self.acc_optimizer, self.acc_target, self.acc_explore)}
        if self.ttc_loss is not None:
            out["ttc"] = (self.ttc_loss, self.ttc_optimizer, self.ttc_target, self.ttc_explore)
        return out

    def state_dict(self) -> dict:
        return {name: {"loss": loss.state_dict(), "optimizer": opt.state_dict(), "eps": explore.eps.clone(),
                       "target_counter": target.counter}
                for name, (loss, opt, target, explore) in self.learners().items()}

    def load_state_dict(self, state: dict) -> None:
        for name, (loss, opt, target, explore) in self.learners().items():
            loss.load_state_dict(state[name]["loss"])
            opt.load_state_dict(state[name]["optimizer"])
            explore.eps.copy_(state[name]["eps"])
            target.counter = state[name]["target_counter"]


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


def _dqn(actor, agent: str, gamma: float, lr: float, target_update_episodes: int):
    loss = DQNLoss(actor, loss_function="l2", delay_value=True, action_space="categorical")
    loss.set_keys(action=(agent, "action"), action_value=(agent, "action_value"),
                  value=(agent, "chosen_action_value"), reward=(agent, "reward"), priority=(agent, "td_error"),
                  done="done", terminated="terminated")
    loss.make_value_estimator(gamma=gamma)
    # counted in episodes: the recipe calls step() once per finished episode
    target = HardUpdateWithStatistics(loss, value_network_update_interval=target_update_episodes)
    optimizer = torch.optim.Adam(loss.parameters(), lr=lr)
    return loss, target, optimizer


def make_agents(method: str, *, hidden: int = 30, gamma: float = 0.95, lr: float = 1e-4,
                target_update_episodes: int = 5, eps_init: float = 1.0, eps_end: float = 0.01,
                ttc_eps_decay: float = 0.99985, acc_eps_decay: float = 0.9998, ttc_period: int = 1,
                zhu_threshold: float = 4.0) -> Agents:
    """Both DQN agents of SAINT-ACC (Table 1), or Zhu's single ACC agent.

    The paper gives the ACC agent "a slightly smaller" decay: 0.9998 by default.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    acc_network = make_q_network(GAP_ACTIONS, hidden=hidden)
    acc_actor = make_acc_actor(acc_network)
    acc_explore = ExponentialEGreedy(Categorical(GAP_ACTIONS), eps_init, eps_end, acc_eps_decay,
                                     action_key=("acc", "action"))
    acc_loss, acc_target, acc_optimizer = _dqn(acc_actor, "acc", gamma, lr, target_update_episodes)
    if method == "zhu":
        policy = make_hierarchical_policy(acc_actor, constant_threshold=zhu_threshold, acc_explore=acc_explore)
        greedy = GreedyDecision(acc_network, constant_threshold=zhu_threshold)
        return Agents(policy, greedy, acc_actor, acc_explore, acc_loss, acc_target, acc_optimizer)
    ttc_network = make_q_network(TTC_ACTIONS, hidden=hidden)
    ttc_actor = make_ttc_actor(ttc_network)
    ttc_explore = ExponentialEGreedy(Categorical(TTC_ACTIONS), eps_init, eps_end, ttc_eps_decay,
                                     action_key=("ttc", "action"))
    # one TTC transition spans ttc_period ACC steps: its bootstrap discounts by gamma^K
    ttc_loss, ttc_target, ttc_optimizer = _dqn(ttc_actor, "ttc", gamma**ttc_period, lr, target_update_episodes)
    policy = make_hierarchical_policy(acc_actor, ttc_actor, acc_explore=acc_explore, ttc_explore=ttc_explore,
                                      ttc_period=ttc_period)
    # the fused greedy decision is the fast path; holding TTC* needs the composable policy
    greedy = (GreedyDecision(acc_network, ttc_network) if ttc_period == 1
              else make_hierarchical_policy(acc_actor, ttc_actor, ttc_period=ttc_period))
    return Agents(policy, greedy, acc_actor, acc_explore, acc_loss, acc_target, acc_optimizer,
                  ttc_actor, ttc_explore, ttc_loss, ttc_target, ttc_optimizer)


def make_replay_buffer(size: int = 100_000, batch_size: int = 64) -> TensorDictReplayBuffer:
    """Table 1: 100k transitions, batches of 64 (uniform sampling)."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size), batch_size=batch_size)


def ttc_transitions(data: TensorDictBase, period: int, gamma: float = 0.95) -> TensorDictBase:
    """The TTC agent's transitions from a batch of ACC steps ``[..., T]``.

    With ``period`` K > 1 the TTC agent acts every K steps, so one of its transitions
    spans K ACC steps: the observation and action at its decision step, the discounted
    sum of the K TTC rewards (sum of gamma^i r_i; its loss bootstraps with gamma^K), and
    the next observation and done flags of the K-th step. Periods must line up with the
    batch (``T`` a multiple of K, episodes a multiple of K steps).
    """
    flat = data.reshape(-1, data.shape[-1]) if data.ndim > 1 else data.unsqueeze(0)
    if period == 1:
        return flat.reshape(-1).select(*TRANSITION_KEYS["ttc"])
    steps = flat.shape[-1]
    if steps % period:
        raise ValueError(f"frames per batch per env ({steps}) must be a multiple of ttc_period={period}")
    first = flat[:, ::period]
    if not (first.get("step_count").squeeze(-1) % period == 0).all():
        raise ValueError(f"ttc_period={period} does not divide the episode length in decisions")
    out = first.select("observation", ("ttc", "action")).clone()
    grouped = flat.reshape(flat.shape[0], steps // period, period)
    discount = gamma ** torch.arange(period, dtype=torch.float32).unsqueeze(-1)  # [K, 1]
    out.set(("next", "ttc", "reward"), (grouped.get(("next", "ttc", "reward")) * discount).sum(-2))
    last = grouped[..., -1]
    for key in (("next", "observation"), ("next", "done"), ("next", "terminated")):
        out.set(key, last.get(key))
    return out.reshape(-1)


def save_checkpoint(path: str | Path, state: dict) -> None:
    """Writes a checkpoint atomically: a temporary file renamed over the old one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path) -> dict:
    if not Path(path).is_file():
        raise FileNotFoundError(f"no checkpoint at {path}: nothing to resume")
    return torch.load(path, weights_only=False)


def policy_state(agents: Agents, config: dict, frames: int) -> dict:
    """The trained actors only (a few KB): enough to rebuild the greedy policy."""
    actors = {"acc": agents.acc_actor.state_dict()}
    if agents.ttc_actor is not None:
        actors["ttc"] = agents.ttc_actor.state_dict()
    return {"config": config, "frames": frames, "actors": actors}


def load_agents(path: str | Path) -> tuple[Agents, dict]:
    """The agents of a trained run with their trained weights, and the run's config.

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).

    Returns:
        the :class:`Agents` (greedy policy in eval mode) and the run's config plus
        ``trained_frames``.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt" if (path / "checkpoint.pt").is_file() else path / "policy.pt"
    state = load_checkpoint(path)
    cfg = {**state["config"], "trained_frames": state["frames"]}
    agents = make_agents(cfg["method"], hidden=cfg["hidden"], ttc_period=cfg["ttc_period"],
                         zhu_threshold=cfg["zhu_threshold"])
    if "actors" in state:
        agents.acc_actor.load_state_dict(state["actors"]["acc"])
        if agents.ttc_actor is not None:
            agents.ttc_actor.load_state_dict(state["actors"]["ttc"])
    else:
        agents.load_state_dict(state["agents"])
    agents.greedy_policy.eval()
    agents.acc_actor.eval()
    return agents, cfg


def load_greedy_policy(path: str | Path) -> tuple[torch.nn.Module, dict]:
    """The greedy policy of a trained run, and the run's config (plus ``trained_frames``).

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).
    """
    agents, cfg = load_agents(path)
    return agents.greedy_policy, cfg
