"""The DQN training loop of SAINT-ACC and of the Zhu baseline, top to bottom.

:class:`TrainConfig` holds every hyperparameter (defaults: the paper's Table 1 and
section 5) and is the command line of ``recipes/saint_acc.py`` and ``recipes/zhu.py``.
:func:`train` collects with TorchRL's ``Collector`` (one SUMO per worker process when
``workers > 1``), fills one replay buffer per agent, updates both DQN losses, logs to
csv and/or an offline wandb run, and checkpoints atomically so that ``resume`` goes on
where a run stopped. A run directory holds the logs, ``checkpoint.pt`` (everything
needed to resume), ``policy.pt`` (the trained actors only, a few KB) and
``summary.json``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.record.loggers import CSVLogger, WandbLogger

from saint_torchrl.environment.demand import TrafficDemand
from saint_torchrl.environment.highway import DECISION_INTERVAL, EPISODE_LENGTH
from saint_torchrl.method.agents import acc_next_observation
from saint_torchrl.method.rewards import PAPER_ALPHA, PAPER_BETA
from saint_torchrl.method.training import (
    METHODS,
    TRANSITION_KEYS,
    AgentSettings,
    load_checkpoint,
    make_agents,
    make_env,
    make_replay_buffer,
    policy_state,
    save_checkpoint,
    ttc_transitions,
)

__all__ = ["ProgressBar", "ProgressFactory", "TrainConfig", "train"]

logger = logging.getLogger(__name__)

LOGGERS = ("csv", "wandb", "both", "none")
# worker i of a multi-worker run draws its episodes from seed + WORKER_SEED_STRIDE * i
WORKER_SEED_STRIDE = 1_000_003


@dataclasses.dataclass
class TrainConfig:
    """Every hyperparameter of a training run; each field is a command-line flag of the recipes.

    Examples:
        >>> cfg = TrainConfig(method="zhu", total_frames=20, episode_length=10, logger="none")
        >>> cfg.run_dir()
        PosixPath('runs/zhu-onramp-s0')
    """

    # what to train
    method: str = "saint"  # "saint" (TTC + ACC agents) or "zhu" (ACC agent, TTC* = 4 s)
    scenario: str = "onramp"  # a catalogue scenario: "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles, 0..1
    merge_inflow: float = TrafficDemand.merge_inflow  # veh/h entering from the on-ramp
    exit_inflow: float = TrafficDemand.exit_inflow  # veh/h leaving by the off-ramp
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h per mainline lane (paper)
    decision_interval: float = DECISION_INTERVAL  # s between ACC decisions (paper)
    episode_length: float = EPISODE_LENGTH  # s of simulated time per episode (paper: 7 min)
    seed: int = 0  # seeds torch and the env's episodes
    # budget and collection
    total_frames: int = 42_000  # ACC decisions in all (100 episodes of 420)
    frames_per_batch: int = 10  # decisions per collector iteration, all workers together
    workers: int = 1  # > 1: one SUMO per worker process
    updates_per_frame: float = 1.0  # gradient steps per collected decision
    warmup_frames: int = 256  # transitions in the buffer before learning starts
    # Table 1
    hidden: int = AgentSettings.hidden  # units of the Q-networks' hidden layer
    gamma: float = AgentSettings.gamma  # discount per ACC decision
    lr: float = AgentSettings.lr  # Adam learning rate
    batch_size: int = 64  # transitions per gradient step
    buffer_size: int = 100_000  # replay capacity per agent, transitions
    target_update_episodes: int = AgentSettings.target_update_episodes  # episodes between target copies
    eps_init: float = AgentSettings.eps_init  # e-greedy start
    eps_end: float = AgentSettings.eps_end  # e-greedy floor
    ttc_eps_decay: float = AgentSettings.ttc_eps_decay  # TTC agent's e-greedy decay per decision
    acc_eps_decay: float = AgentSettings.acc_eps_decay  # ACC agent's decay ("slightly smaller")
    # rewards and hierarchy
    alpha: tuple[float, float, float] = PAPER_ALPHA  # R_TTC weights: false positives, false negatives, collisions
    beta: tuple[float, float, float] = PAPER_BETA  # R_ACC weights: efficiency, safety, comfort
    ttc_period: int = AgentSettings.ttc_period  # the TTC agent decides every K ACC decisions
    zhu_threshold: float = AgentSettings.zhu_threshold  # s, Zhu's fixed TTC*
    # output
    logger: str = "csv"  # "csv", "wandb" (offline without an API key), "both" or "none"
    out_dir: str = ""  # run directory; default runs/<method>-<scenario>-s<seed>
    checkpoint_frames: int = 4200  # decisions between checkpoints (and one at the end)
    resume: bool = False  # go on from out_dir's checkpoint.pt
    progress: bool = True  # show a progress bar (drawn by the recipe, through train's on_batch)
    torch_threads: int = 1  # tiny MLPs: more threads only contend with SUMO for cores

    def run_dir(self) -> Path:
        return Path(self.out_dir or f"runs/{self.method}-{self.scenario}-s{self.seed}")

    def env_kwargs(self) -> dict:
        """The env settings of this run (for :func:`~saint_torchrl.method.training.make_env`)."""
        return dict(
            scenario=self.scenario,
            penetration_rate=self.penetration_rate,
            merge_inflow=self.merge_inflow,
            exit_inflow=self.exit_inflow,
            mainline_inflow=self.mainline_inflow,
            decision_interval=self.decision_interval,
            episode_length=self.episode_length,
        )

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values."""
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.logger not in LOGGERS:
            raise ValueError(f"logger must be one of {LOGGERS}, got {self.logger!r}")
        for name in (
            "total_frames",
            "frames_per_batch",
            "batch_size",
            "buffer_size",
            "checkpoint_frames",
            "workers",
            "ttc_period",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.frames_per_batch % self.workers:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of workers ({self.workers})"
            )
        if (self.frames_per_batch // self.workers) % self.ttc_period:
            raise ValueError(
                f"frames_per_batch / workers ({self.frames_per_batch // self.workers}) must be a "
                f"multiple of ttc_period ({self.ttc_period})"
            )
        if self.updates_per_frame < 0:
            raise ValueError(f"updates_per_frame must be >= 0, got {self.updates_per_frame}")


def _exploration_seed(seed: int, worker: int, first_episode: int) -> int:
    """The torch seed of a collector worker: its own e-greedy stream, the same on every rerun."""
    return int(np.random.SeedSequence([seed, worker, first_episode]).generate_state(1)[0])


def _worker_env(
    make: Callable[..., EnvBase], *, seed: int, first_episode: int, exploration_seed: int, trainer_pid: int
) -> EnvBase:
    """A collector worker's env; in the worker process, it also seeds the worker's exploration.

    Worker processes draw their e-greedy decisions from torch's global generator, which
    TorchRL leaves unseeded there: seeding it here makes a multi-worker run reproducible.
    The trainer's own process (which may build an env for specs) keeps its generator.
    """
    if os.getpid() != trainer_pid:
        torch.manual_seed(exploration_seed)
    return make(seed=seed, first_episode=first_episode)


def make_loggers(cfg: TrainConfig, run_dir: Path) -> list:
    name = run_dir.name
    loggers = []
    if cfg.logger in ("csv", "both"):
        loggers.append(CSVLogger(name, log_dir=str(run_dir / "csv")))
    if cfg.logger in ("wandb", "both"):
        # offline unless the user has an API key: a run never blocks on the network
        offline = not os.environ.get("WANDB_API_KEY") or os.environ.get("WANDB_MODE") == "offline"
        loggers.append(
            WandbLogger(
                name,
                offline=offline,
                save_dir=str(run_dir),
                project="saint-torchrl",
                config=dataclasses.asdict(cfg),
                log_env_packages=False,
            )
        )
    return loggers


# what may differ between a run and its resumption
RESUME_FREE = {
    "total_frames",
    "resume",
    "progress",
    "logger",
    "out_dir",
    "checkpoint_frames",
    "torch_threads",
    "workers",
    "frames_per_batch",
}


def check_resumable(saved: dict, cfg: TrainConfig) -> None:
    """Raises ``ValueError`` when ``cfg`` changes what a resumed run must keep."""

    def same(old, new) -> bool:
        return (tuple(old) if isinstance(old, list) else old) == new

    changed = {
        k: (saved[k], v)
        for k, v in dataclasses.asdict(cfg).items()
        if k not in RESUME_FREE and k in saved and not same(saved[k], v)
    }
    if changed:
        detail = ", ".join(f"{k}: {old!r} -> {new!r}" for k, (old, new) in changed.items())
        raise ValueError(f"--resume with a different configuration ({detail}); start a new run instead")


class ProgressBar(Protocol):
    """What the library needs of a progress bar (``tqdm`` is one)."""

    def update(self, n: int) -> object: ...
    def set_postfix(self, **values: object) -> object: ...
    def close(self) -> object: ...


# Called like tqdm(total=..., initial=..., desc=..., unit=...): the library draws no bar itself.
ProgressFactory = Callable[..., ProgressBar]


def train(cfg: TrainConfig, progress: ProgressFactory | None = None) -> dict:
    """Trains the agents of ``cfg.method``; returns the run's summary (also in ``summary.json``).

    Args:
        cfg: the run.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
    """
    cfg.validate()
    run_dir = cfg.run_dir()
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    make = functools.partial(
        make_env, cfg.method, alpha=cfg.alpha, beta=cfg.beta, zhu_threshold=cfg.zhu_threshold, **cfg.env_kwargs()
    )
    make(seed=cfg.seed).close()  # bad arguments fail here, before any SUMO or worker starts
    agents = make_agents(
        cfg.method,
        hidden=cfg.hidden,
        gamma=cfg.gamma,
        lr=cfg.lr,
        target_update_episodes=cfg.target_update_episodes,
        eps_init=cfg.eps_init,
        eps_end=cfg.eps_end,
        ttc_eps_decay=cfg.ttc_eps_decay,
        acc_eps_decay=cfg.acc_eps_decay,
        ttc_period=cfg.ttc_period,
        zhu_threshold=cfg.zhu_threshold,
    )
    buffers = {name: make_replay_buffer(cfg.buffer_size, cfg.batch_size) for name in agents}

    frames = episodes = 0
    updates_owed, history, earlier_wall = 0.0, [], 0.0
    checkpoint_path = run_dir / "checkpoint.pt"
    if cfg.resume:
        state = load_checkpoint(checkpoint_path)
        check_resumable(state["config"], cfg)
        agents.load_state_dict(state["agents"])
        for name, buffer in buffers.items():
            buffer.load_state_dict(state["buffers"][name])
        frames, episodes = state["frames"], state["episodes"]
        updates_owed, history, earlier_wall = state["updates_owed"], state["history"], state["wall_time_s"]
        torch.set_rng_state(state["torch_rng"])
        logger.info("resumed from %s at frame %d (episode %d)", checkpoint_path, frames, episodes)

    def checkpoint() -> None:
        save_checkpoint(
            checkpoint_path,
            {
                "config": dataclasses.asdict(cfg),
                "frames": frames,
                "episodes": episodes,
                "agents": agents.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "buffers": {name: buffer.state_dict() for name, buffer in buffers.items()},
                "updates_owed": updates_owed,
                "history": history,
                "wall_time_s": earlier_wall + time.perf_counter() - start,
            },
        )

    remaining = cfg.total_frames - frames
    if remaining <= 0:
        logger.info("%s already holds %d frames >= total_frames: nothing to train", checkpoint_path, frames)
        return json.loads((run_dir / "summary.json").read_text())
    loggers = make_loggers(cfg, run_dir)
    # a resumed run goes on with its seeds' next episodes
    first_episode = episodes // cfg.workers
    if cfg.workers == 1:
        collector = Collector(
            make(seed=cfg.seed, first_episode=first_episode),
            agents.policy,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=remaining,
            auto_register_policy_transforms=False,
        )
    else:  # one SUMO per worker process, distinct seeds, synchronous batches
        makers = [
            functools.partial(
                _worker_env,
                make,
                seed=cfg.seed + WORKER_SEED_STRIDE * i,
                first_episode=first_episode,
                exploration_seed=_exploration_seed(cfg.seed, i, first_episode),
                trainer_pid=os.getpid(),
            )
            for i in range(cfg.workers)
        ]
        collector = Collector(
            makers,
            agents.policy,
            backend="process",
            num_collectors=cfg.workers,
            sync=True,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=remaining,
        )
    bar = (
        progress(total=cfg.total_frames, initial=frames, desc=f"{cfg.method} {cfg.scenario}", unit="frame")
        if progress is not None and cfg.progress
        else None
    )
    start, last_checkpoint, first_frame = time.perf_counter(), frames, frames
    for data in collector:
        traffic = data.get(("next", "traffic"))
        metrics = {
            key: traffic[key].float().mean().item()
            for key in ("near_collisions", "collisions", "mean_speed", "mean_abs_accel", "mean_abs_jerk")
        }
        data = data.exclude("traffic", ("next", "traffic"))
        acc_next_observation(data)
        buffers["acc"].extend(data.reshape(-1).select(*TRANSITION_KEYS["acc"]))
        if "ttc" in buffers:
            buffers["ttc"].extend(ttc_transitions(data, cfg.ttc_period, cfg.gamma))
        frames += data.numel()

        if len(buffers["acc"]) >= cfg.warmup_frames:  # no backlog of updates from the warm-up
            updates_owed += cfg.updates_per_frame * data.numel()
        losses: dict[str, list[float]] = {name: [] for name in buffers}
        while updates_owed >= 1:
            updates_owed -= 1
            for name, learner in agents.items():
                loss = learner.loss(buffers[name].sample())["loss"]
                learner.optimizer.zero_grad()
                loss.backward()
                learner.optimizer.step()
                losses[name].append(loss.item())
        for name, learner in agents.items():
            # epsilon decays per decision of that agent: the TTC agent decides every ttc_period
            learner.explore.step(data.numel() // (cfg.ttc_period if name == "ttc" else 1))
        if cfg.workers > 1:
            collector.update_policy_weights_()  # new weights and epsilon to the worker processes

        done = data.get(("next", "done")).squeeze(-1)
        for _ in range(int(done.sum())):
            episodes += 1
            for learner in agents.values():
                learner.target.step()  # copies the target every target_update_episodes episodes
        for name, learner in agents.items():
            metrics[f"{name}/eps"] = float(learner.explore.eps)
            metrics[f"{name}/reward"] = data.get(("next", name, "reward")).mean().item()
            if losses[name]:
                metrics[f"{name}/loss"] = sum(losses[name]) / len(losses[name])
            if done.any():
                metrics[f"{name}/episode_reward"] = data.get(("next", name, "episode_reward"))[done].mean().item()
        metrics["episodes"] = episodes
        metrics["frames_per_second"] = (frames - first_frame) / (time.perf_counter() - start)
        for log in loggers:
            for key, value in metrics.items():
                log.log_scalar(key, value, step=frames)
        if done.any():
            history.append(
                {"frames": frames, "episodes": episodes, **{k: v for k, v in metrics.items() if "episode_reward" in k}}
            )
        if frames - last_checkpoint >= cfg.checkpoint_frames:
            checkpoint()
            last_checkpoint = frames
        if bar is not None:
            bar.update(data.numel())
            bar.set_postfix(eps=f"{metrics['acc/eps']:.2f}", speed=f"{metrics['mean_speed']:.1f}")
    if bar is not None:
        bar.close()
    collector.shutdown()
    checkpoint()
    save_checkpoint(run_dir / "policy.pt", policy_state(agents, dataclasses.asdict(cfg), frames))
    wall = earlier_wall + time.perf_counter() - start
    summary = {
        "method": cfg.method,
        "scenario": cfg.scenario,
        "frames": frames,
        "episodes": episodes,
        "wall_time_s": wall,
        "run_dir": str(run_dir),
        "episode_rewards": history,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    for log in loggers:
        if isinstance(log, WandbLogger):
            log.experiment.finish()
    return summary
