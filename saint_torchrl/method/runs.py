"""What every training run shares, whatever its algorithm: config, collection, logs, checkpoints.

:class:`RunConfig` (written torch-free in :mod:`saint_torchrl.method.training_configs`) holds the
fields of a run that do not depend on the algorithm (what to train, the budget, the
output); ``TrainConfig`` (DQN) and ``PPOConfig`` add their own. :class:`TrainingRun` is
the plumbing of one run: its folder, the collector (one SUMO per worker process when
``workers > 1``, each worker's exploration seeded), the csv/wandb loggers, the per-batch
traffic metrics and episode counts, atomic checkpoints and ``resume``, ``policy.pt`` and
``summary.json``. The algorithms' loops (``trainer.train``, ``ppo.train_ppo``) read top to
bottom around it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import os
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.record.loggers import CSVLogger, WandbLogger
from torchrl.weight_update import MultiProcessWeightSyncScheme

from saint_torchrl.environment.conditions import unused_settings
from saint_torchrl.environment.sumo import SumoError
from saint_torchrl.manifest import run_manifest, write_manifest
from saint_torchrl.method.checkpoints import policy_state, save_checkpoint
from saint_torchrl.method.cost import COST_KEY, EPISODE_COST_KEY, mean_episode_cost
from saint_torchrl.method.policy_file import load_checkpoint
from saint_torchrl.method.training import make_env as default_make_env
from saint_torchrl.method.training_configs import (  # torch-free, for the recipes' --help; re-exported here
    COLLECTOR_BACKENDS,
    SETTINGS_BEFORE_THEY_EXISTED,
    RunConfig,
)

__all__ = [
    "ATTEMPTS",
    "COLLECTOR_BACKENDS",
    "SETTINGS_BEFORE_THEY_EXISTED",
    "ProgressBar",
    "ProgressFactory",
    "RunConfig",
    "TrainingRun",
    "retry_after",
    "wandb_logger",
]

logger = logging.getLogger(__name__)

# The one failure policy, of training episodes (TrainingRun.batches) and evaluation runs
# (reproduction.sweeps): what fails is tried once more from its seed, then recorded as failed
# and the work goes on with the next one.
ATTEMPTS = 2
# worker i of a multi-worker run draws its episodes from seed + WORKER_SEED_STRIDE * i
WORKER_SEED_STRIDE = 1_000_003
TRAFFIC_METRICS = ("near_collisions", "collisions", "mean_speed", "mean_abs_accel", "mean_abs_jerk")
# what the run's history (checkpoint, summary.json) keeps per batch that ends an episode, beside the episode rewards
HISTORY_KEYS = (EPISODE_COST_KEY, "lagrangian", "unslotted_total")


class ProgressBar(Protocol):
    """What the library needs of a progress bar (``tqdm`` is one)."""

    def update(self, n: int) -> object: ...
    def set_postfix(self, **values: object) -> object: ...
    def close(self) -> object: ...


# Called like tqdm(total=..., initial=..., desc=..., unit=...): the library draws no bar itself.
ProgressFactory = Callable[..., ProgressBar]


def retry_after(attempt: int) -> bool:
    """Whether a training episode or an evaluation run whose ``attempt``-th try failed is tried again.

    Examples:
        >>> retry_after(1), retry_after(2)  # retried once from its seed, then recorded as failed
        (True, False)
    """
    return attempt < ATTEMPTS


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
    "backend",
    "ray_address",
    "sumo_backend",
}


def check_resumable(saved: dict, cfg: RunConfig) -> None:
    """Raises ``ValueError`` when ``cfg`` changes what a resumed run must keep."""
    # a config saved before runs recorded their algorithm is a DQN run's (RunConfig's own)
    algorithm, saved_algorithm = cfg.algorithm, saved.get("algorithm", RunConfig.algorithm)
    if algorithm != saved_algorithm:
        raise ValueError(f"--resume of a {saved_algorithm} run with the {algorithm} recipe; start a new run instead")

    def same(old, new) -> bool:
        return (tuple(old) if isinstance(old, list) else old) == new

    saved = {**SETTINGS_BEFORE_THEY_EXISTED, **saved}  # a setting added later had its old value then
    unused = unused_settings(cfg.scenario)  # a flow the scenario does not have cannot change its traffic
    changed = {
        k: (saved[k], v)
        for k, v in dataclasses.asdict(cfg).items()
        if k not in RESUME_FREE and k not in unused and k in saved and not same(saved[k], v)
    }
    if changed:
        detail = ", ".join(f"{k}: {old!r} -> {new!r}" for k, (old, new) in changed.items())
        raise ValueError(f"--resume with a different configuration ({detail}); start a new run instead")


def make_loggers(cfg: RunConfig, run_dir: Path, manifest: dict | None = None) -> list:
    """The run's loggers, each given the config and the run's manifest (csv: ``texts/hparams0.txt``)."""
    name = run_dir.name
    loggers = []
    if cfg.logger in ("csv", "both"):
        csv_logger = CSVLogger(name, log_dir=str(run_dir / "csv"))
        config = {**dataclasses.asdict(cfg), "algorithm": cfg.algorithm}
        csv_logger.log_hparams({**config, "manifest": json.dumps(manifest)} if manifest else config)
        loggers.append(csv_logger)
    if cfg.logger in ("wandb", "both"):
        loggers.append(
            wandb_logger(name, run_dir, {**dataclasses.asdict(cfg), **({"manifest": manifest} if manifest else {})})
        )
    return loggers


def wandb_logger(name: str, save_dir: str | Path, config: dict) -> WandbLogger:
    """TorchRL's wandb logger in the project ``saint-torchrl``, offline unless the user has an API key.

    Offline by default, so that a run never blocks on the network (``wandb sync`` uploads it later).
    """
    offline = not os.environ.get("WANDB_API_KEY") or os.environ.get("WANDB_MODE") == "offline"
    return WandbLogger(
        name, offline=offline, save_dir=str(save_dir), project="saint-torchrl", config=config, log_env_packages=False
    )


def asynchronous_weights() -> dict:
    """The collector arguments that keep an asynchronous run reproducible.

    TorchRL's asynchronous collector tells its worker to collect the next batch as soon as
    it hands one over, so the worker collects while the learner updates. With shared-memory
    weights (TorchRL's default) every optimiser step would reach the worker mid-batch, at a
    moment set by timing. Here the worker keeps its own copy, which TorchRL replaces only at
    the hand-over, before the worker goes on: the batch after batch k is collected with the
    weights the learner had once it finished updating on batch k - 1, whatever the timing.

    ``use_buffers``: the worker writes each batch into one shared-memory buffer and hands over
    its index, the learner copying it out. Left to TorchRL's default, the worker put every batch
    through the queue as a new tensordict in shared memory: its 61 tensors each a shared-memory
    segment, each passed as a file descriptor over a socket: a cost per batch that handing over
    an index does not have. The batches' contents are the same either way (the same bits).
    """
    return {
        "update_at_each_batch": True,
        "weight_sync_schemes": {"policy": MultiProcessWeightSyncScheme()},
        "use_buffers": True,
    }


def _exploration_seed(seed: int, worker: int, first_episode: int) -> int:
    """The torch seed of a collector worker: its own exploration stream, the same on every rerun."""
    return int(np.random.SeedSequence([seed, worker, first_episode]).generate_state(1)[0])


def _worker_env(
    make: Callable[..., EnvBase], *, seed: int, first_episode: int, exploration_seed: int, trainer_pid: int
) -> EnvBase:
    """A collector worker's env; in the worker process, it also seeds the worker's exploration.

    Worker processes draw their exploration from torch's global generator, which TorchRL
    leaves unseeded there: seeding it here makes a multi-worker run reproducible. The
    trainer's own process (which may build an env for specs) keeps its generator.
    """
    if os.getpid() != trainer_pid:
        torch.manual_seed(exploration_seed)
    return make(seed=seed, first_episode=first_episode)


class TrainingRun:
    """The plumbing of one training run around an algorithm's loop.

    Construct it first (it seeds torch, checks the env's arguments before any SUMO
    starts, and makes the run folder), build the agents, then :meth:`resume` (a no-op
    unless ``cfg.resume``), iterate :meth:`batches` (a collector that outlives a failed
    episode) and call :meth:`record` per batch;
    :meth:`finish` writes the last checkpoint, ``policy.pt`` and ``summary.json``.

    Args:
        cfg: the run's config.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
        make_env: what builds the run's envs, called as ``make_env(seed=..., first_episode=...)``
            (default: :func:`~saint_torchrl.method.training.make_env` with ``cfg``'s method,
            rewards, cost and traffic; the multi-agent runs give their own).
    """

    def __init__(
        self, cfg: RunConfig, progress: ProgressFactory | None = None, *, make_env: Callable[..., EnvBase] | None = None
    ):
        cfg.validate()
        self.cfg = cfg
        self.dir = cfg.run_dir()
        self.checkpoint_path = self.dir / "checkpoint.pt"
        if cfg.resume and not self.checkpoint_path.is_file():  # before the folder exists: a typo makes none
            raise FileNotFoundError(f"no checkpoint at {self.checkpoint_path}: nothing to resume")
        torch.manual_seed(cfg.seed)
        torch.set_num_threads(cfg.torch_threads)
        self.make_env = make_env or functools.partial(
            default_make_env,
            cfg.method,
            alpha=cfg.alpha,
            beta=cfg.beta,
            zhu_threshold=cfg.zhu_threshold,
            ttc_reading=cfg.ttc_reading,
            efficiency=cfg.efficiency,
            zhu_collision_penalty=cfg.zhu_collision_penalty,
            cost=cfg.cost,
            **cfg.env_kwargs(),
            **cfg.simulation_kwargs(),
        )
        self.make_env(seed=cfg.seed).close()  # bad arguments fail here, before any SUMO or worker starts
        self.dir.mkdir(parents=True, exist_ok=True)  # only once every setting is known good
        # what a reader needs to redo the run elsewhere; a resumed run on another setup keeps the earlier one
        self.manifest = write_manifest(
            self.dir / "manifest.json", run_manifest("training", self.config_record(), seeds=self.derived_seeds())
        )
        self.progress = progress
        self.frames = self.episodes = 0
        self.history: list[dict] = []
        self.earlier_wall = 0.0
        self._start = time.perf_counter()
        self._last_checkpoint = 0
        self._first_frame = 0
        self._bar: ProgressBar | None = None
        self._loggers: list = []
        self._resumed_rng: torch.Tensor | None = None
        self._collector: Collector | None = None
        self.failed_episodes: list[dict] = []  # episodes SUMO failed in: {"episode", "error", "retried"}
        # gradient steps per agent so far; None: unknown (resumed from a checkpoint written before the count)
        self.updates: dict[str, int] | None = {}

    def resume(self) -> dict | None:
        """The checkpoint's state when ``cfg.resume`` (frames, episodes, history and torch's RNG restored)."""
        if not self.cfg.resume:
            return None
        state = load_checkpoint(self.checkpoint_path)
        check_resumable(state["config"], self.cfg)
        left, batch = self.cfg.total_frames - state["frames"], self.cfg.frames_per_batch
        if left > 0 and left % batch:  # the collector would round the budget up past total_frames
            raise ValueError(
                f"frames_per_batch must divide the frames left on --resume: the checkpoint holds "
                f"{state['frames']} of total_frames={self.cfg.total_frames}, {left} left, got frames_per_batch={batch}"
            )
        self.frames, self.episodes = state["frames"], state["episodes"]
        self.history, self.earlier_wall = state["history"], state["wall_time_s"]
        self.failed_episodes = state.get("failed_episodes", [])
        self.updates = state.get("updates")  # a checkpoint from before the count: unknown from here on
        # restored once the collector exists: building one draws from torch's generator,
        # which the uninterrupted run did before its first frame, not at this one
        self._resumed_rng = state["torch_rng"]
        torch.set_rng_state(state["torch_rng"])
        logger.info("resumed from %s at frame %d (episode %d)", self.checkpoint_path, self.frames, self.episodes)
        return state

    @property
    def remaining(self) -> int:
        return self.cfg.total_frames - self.frames

    def done_summary(self) -> dict:
        """The summary of a run that already holds its budget."""
        logger.info("%s already holds %d frames >= total_frames: nothing to train", self.checkpoint_path, self.frames)
        return json.loads((self.dir / "summary.json").read_text())

    def collector(self, policy: torch.nn.Module) -> Collector:
        """TorchRL's collector over this run's envs; the first one also starts the loggers and the progress bar."""
        cfg = self.cfg
        first = self._collector is None  # not a fresh collector after a failed episode
        if first:
            self._loggers = make_loggers(cfg, self.dir, self.manifest)
        # a resumed run goes on with its seeds' next episodes; a skipped failed episode is passed over
        first_episode = self.episodes // cfg.workers + self.skipped_episodes
        if not cfg.remote_workers:
            collector = Collector(
                self.make_env(seed=cfg.seed, first_episode=first_episode),
                policy,
                frames_per_batch=cfg.frames_per_batch,
                total_frames=self.remaining,
                auto_register_policy_transforms=False,
            )
        else:  # one SUMO per worker process, distinct seeds, synchronous batches
            makers = [
                functools.partial(
                    _worker_env,
                    self.make_env,
                    seed=cfg.seed + WORKER_SEED_STRIDE * i,
                    first_episode=first_episode,
                    exploration_seed=_exploration_seed(cfg.seed, i, first_episode),
                    trainer_pid=os.getpid(),
                )
                for i in range(cfg.workers)
            ]
            options = {}
            if cfg.backend == "ray":  # one Ray actor per worker, each with its SUMO
                options = {
                    "remote_configs": {"num_cpus": 1},
                    "ray_init_config": {"address": cfg.ray_address} if cfg.ray_address else {},
                }
            collector = Collector(
                makers,
                policy,
                backend=cfg.backend,
                num_collectors=cfg.workers,
                sync=not cfg.async_collection,
                frames_per_batch=cfg.frames_per_batch,
                total_frames=self.remaining,
                backend_options=options or None,
                **(asynchronous_weights() if cfg.async_collection else {}),
            )
            if cfg.backend == "ray":
                collector.update_policy_weights_()  # the remote copies start from the learner's weights
        if not first:
            return collector
        if self.progress is not None and cfg.progress:
            self._bar = self.progress(
                total=cfg.total_frames,
                initial=self.frames,
                desc=f"{cfg.run_prefix or cfg.method} {cfg.scenario}",
                unit="frame",
            )
        self._start, self._last_checkpoint, self._first_frame = time.perf_counter(), self.frames, self.frames
        if self._resumed_rng is not None:
            torch.set_rng_state(self._resumed_rng)
            self._resumed_rng = None
        return collector

    def count_updates(self, steps: Mapping[str, int]) -> None:
        """Adds a batch's gradient steps per agent (every agent, 0 included) to the run's count."""
        if self.updates is None:
            return
        for name, taken in steps.items():
            self.updates[name] = self.updates.get(name, 0) + int(taken)

    def updates_of(self, agents) -> dict[str, int] | None:
        """The gradient steps each of ``agents`` took, as policy files record them; None when unknown."""
        if self.updates is None:
            return None
        return {name: self.updates.get(name, 0) for name in agents}

    @property
    def skipped_episodes(self) -> int:
        """Episodes given up on: SUMO failed in them twice."""
        return sum(not failure["retried"] for failure in self.failed_episodes)

    def batches(self, policy: torch.nn.Module) -> Iterator[TensorDictBase]:
        """The collector's batches until the budget is spent, through SUMO failures.

        An episode in which SUMO fails (:class:`~saint_torchrl.environment.sumo.common.SumoError`:
        the env closed itself) is retried once from its seed in a fresh collector; a
        second failure is recorded and the run goes on with the next episode. Failures are
        logged, kept in the checkpoint and listed in ``summary.json`` (``failed_episodes``);
        the frames of the failed attempt stay (they are valid transitions). Collection in
        this process only: a failure in a worker process stops the run, as before.
        """
        while self.remaining > 0:
            self._collector = self.collector(policy)
            try:
                yield from self._collector
                return
            except SumoError as error:
                if self.cfg.remote_workers:
                    raise
                self._collector.shutdown()
                episode = self.episodes + self.skipped_episodes
                attempt = 1 + sum(f["episode"] == episode for f in self.failed_episodes)
                retried = retry_after(attempt)
                self.failed_episodes.append({"episode": episode, "error": str(error), "retried": retried})
                logger.warning(
                    "episode %d failed (%s); %s", episode, error, "retrying it once" if retried else "skipping it"
                )

    @property
    def current_collector(self) -> Collector:
        """The collector :meth:`batches` is iterating (to send new weights to its workers)."""
        if self._collector is None:
            raise RuntimeError("no collector yet: iterate batches() first")
        return self._collector

    @staticmethod
    def traffic_metrics(data: TensorDictBase) -> dict[str, float]:
        """The batch's mean per-decision traffic scalars."""
        traffic = data.get(("next", "traffic"))
        return {key: traffic[key].float().mean().item() for key in TRAFFIC_METRICS}

    def count_batch(self, data: TensorDictBase) -> int:
        """Adds the batch's frames and finished episodes to the run's counts; returns the episodes it finished."""
        self.frames += data.numel()
        ended = int(data.get(("next", "done")).sum())
        self.episodes += ended
        return ended

    def record(
        self,
        data: TensorDictBase,
        metrics: dict[str, Any],
        agents,
        checkpoint: Callable[[], dict],
        postfix: dict[str, str],
    ) -> None:
        """Per batch, after the updates: rewards, costs and episode sums, logs, history, checkpoint, bar."""
        done = data.get(("next", "done")).squeeze(-1)
        for name in agents:
            metrics[f"{name}/reward"] = data.get(("next", name, "reward")).mean().item()
            if done.any():
                metrics[f"{name}/episode_reward"] = data.get(("next", name, "episode_reward"))[done].mean().item()
        cost = data.get(("next", COST_KEY), None)
        if cost is not None:  # the cost channel, beside the rewards
            metrics["cost"] = cost.mean().item()
            if done.any():
                metrics[EPISODE_COST_KEY] = mean_episode_cost(data)
        metrics["episodes"] = self.episodes
        metrics["frames_per_second"] = (self.frames - self._first_frame) / (time.perf_counter() - self._start)
        for log in self._loggers:
            for key, value in metrics.items():
                log.log_scalar(key, value, step=self.frames)
        if done.any():
            self.history.append(
                {
                    "frames": self.frames,
                    "episodes": self.episodes,
                    **{k: v for k, v in metrics.items() if k in HISTORY_KEYS or "episode_reward" in k},
                }
            )
        if self.frames - self._last_checkpoint >= self.cfg.checkpoint_frames:
            self.save(checkpoint())
            self._last_checkpoint = self.frames
        if self._bar is not None:
            self._bar.update(data.numel())
            self._bar.set_postfix(**postfix)

    def derived_seeds(self) -> dict:
        """The seeds the run derives from ``cfg.seed``: torch's, each worker's episodes (and exploration)."""
        seeds: dict = {
            "torch_seed": self.cfg.seed,
            "worker_env_seeds": [self.cfg.seed + WORKER_SEED_STRIDE * i for i in range(self.cfg.workers)],
        }
        if self.cfg.remote_workers:  # depends on where a (resumed) collector starts: the rule, not numbers
            seeds["worker_exploration_seeds"] = "numpy SeedSequence([seed, worker, first episode]).generate_state(1)"
        return seeds

    def config_record(self) -> dict:
        """The run's config as files store it, with the algorithm that trained it."""
        return {**dataclasses.asdict(self.cfg), "algorithm": self.cfg.algorithm}

    def save(self, algorithm_state: dict) -> None:
        """An atomic checkpoint: the algorithm's state plus the run's own."""
        save_checkpoint(
            self.checkpoint_path,
            {
                "config": self.config_record(),
                "frames": self.frames,
                "episodes": self.episodes,
                "torch_rng": torch.get_rng_state(),
                "history": self.history,
                "failed_episodes": self.failed_episodes,
                "updates": self.updates,
                "wall_time_s": self.earlier_wall + time.perf_counter() - self._start,
                "manifest": self.manifest,
                **algorithm_state,
            },
        )

    def finish(self, checkpoint: Callable[[], dict], agents) -> dict:
        """Closes collection; writes the last checkpoint, ``policy.pt`` and ``summary.json``."""
        if self._bar is not None:
            self._bar.close()
        if self._collector is not None:
            self._collector.shutdown()
        self.save(checkpoint())
        save_checkpoint(
            self.dir / "policy.pt",
            {
                **policy_state(agents, self.config_record(), self.frames, updates=self.updates_of(agents)),
                "manifest": self.manifest,
            },
            keep_previous=False,
        )
        summary = {
            "method": self.cfg.method,
            "scenario": self.cfg.scenario,
            "frames": self.frames,
            "episodes": self.episodes,
            "updates": self.updates_of(agents),  # gradient steps per agent (None: unknown, an older checkpoint)
            "wall_time_s": self.earlier_wall + time.perf_counter() - self._start,
            "run_dir": str(self.dir),
            "failed_episodes": self.failed_episodes,
            "episode_rewards": self.history,
            "manifest": self.manifest,
        }
        if self.cfg.algorithm != RunConfig.algorithm:  # a DQN run's summary names no algorithm
            summary["algorithm"] = self.cfg.algorithm
        (self.dir / "summary.json").write_text(json.dumps(summary, indent=1))
        for log in self._loggers:
            if isinstance(log, WandbLogger):
                log.experiment.finish()
        return summary
