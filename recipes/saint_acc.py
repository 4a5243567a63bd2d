"""Train SAINT-ACC (both DQN agents) or the Zhu baseline on a SUMO highway.

    python recipes/saint_acc.py                                  # SAINT-ACC, paper defaults
    python recipes/saint_acc.py --total-frames 2000 --logger csv # a short run
    python recipes/saint_acc.py --method zhu                     # = recipes/zhu.py
    python recipes/saint_acc.py --resume --out-dir runs/saint-onramp-s0

Every hyperparameter is a field of ``Config`` below (defaults: the paper's Table 1 and
section 5) and a command-line flag of the same name. A run directory holds the logs
(csv and/or an offline wandb run), ``checkpoint.pt`` (everything needed to resume,
written atomically every ``checkpoint_frames`` and at the end), ``policy.pt`` (the
trained actors only, a few KB) and ``summary.json``.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import sys
import time
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.record.loggers import CSVLogger, WandbLogger
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from saint_torchrl.training import (  # noqa: E402
    TRANSITION_KEYS, load_checkpoint, make_agents, make_env, make_replay_buffer, policy_state, save_checkpoint,
    ttc_transitions,
)
from saint_torchrl.agents import acc_next_observation  # noqa: E402


@dataclasses.dataclass
class Config:
    # what to train
    method: str = "saint"             # "saint" (TTC + ACC agents) or "zhu" (ACC agent, TTC* = 4 s)
    scenario: str = "onramp"          # "onramp" or "offramp"
    penetration_rate: float = 0.2     # share of equipped vehicles
    merge_inflow: float = 1200.0      # veh/h (on-ramp)
    exit_inflow: float = 1000.0       # veh/h (off-ramp)
    mainline_inflow: float = 1800.0   # veh/h/lane (paper)
    decision_interval: float = 1.0    # s (paper)
    episode_length: float = 420.0     # s, 7 min (paper)
    seed: int = 0
    # budget and collection
    total_frames: int = 42_000        # ACC decisions: 100 episodes of 420
    frames_per_batch: int = 10        # per collector iteration (all workers together)
    workers: int = 1                  # > 1: one SUMO per process (ParallelEnv)
    updates_per_frame: float = 1.0    # gradient steps per collected decision
    warmup_frames: int = 256          # transitions in the buffer before learning starts
    # Table 1
    hidden: int = 30
    gamma: float = 0.95
    lr: float = 1e-4
    batch_size: int = 64
    buffer_size: int = 100_000
    target_update_episodes: int = 5
    eps_init: float = 1.0
    eps_end: float = 0.01
    ttc_eps_decay: float = 0.99985
    acc_eps_decay: float = 0.9998     # "slightly smaller" than the TTC agent's
    # rewards and hierarchy
    alpha: tuple = (1.0, 2.0, 10.0)   # TTC reward weights (FP, FN, collisions)
    beta: tuple = (1.0, 1.0, 1.0)     # ACC reward weights (efficiency, safety, comfort)
    ttc_period: int = 1               # the TTC agent decides every K ACC decisions
    zhu_threshold: float = 4.0        # s, Zhu's fixed TTC*
    # output
    logger: str = "csv"               # "csv", "wandb", "both" or "none"
    out_dir: str = ""                 # default runs/<method>-<scenario>-s<seed>
    checkpoint_frames: int = 4200
    resume: bool = False
    progress: bool = True
    torch_threads: int = 1            # tiny MLPs: more threads only contend with SUMO for cores

    def run_dir(self) -> Path:
        return Path(self.out_dir or f"runs/{self.method}-{self.scenario}-s{self.seed}")

    def validate(self) -> None:
        if self.logger not in ("csv", "wandb", "both", "none"):
            raise ValueError(f"logger must be csv, wandb, both or none, got {self.logger!r}")
        for name in ("total_frames", "frames_per_batch", "batch_size", "buffer_size", "checkpoint_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.frames_per_batch % self.workers:
            raise ValueError(f"frames_per_batch ({self.frames_per_batch}) must be a multiple of workers ({self.workers})")
        if (self.frames_per_batch // self.workers) % self.ttc_period:
            raise ValueError(f"frames_per_batch / workers ({self.frames_per_batch // self.workers}) must be a multiple "
                             f"of ttc_period ({self.ttc_period})")
        if self.updates_per_frame < 0:
            raise ValueError(f"updates_per_frame must be >= 0, got {self.updates_per_frame}")


def make_loggers(cfg: Config, run_dir: Path) -> list:
    name = run_dir.name
    loggers = []
    if cfg.logger in ("csv", "both"):
        loggers.append(CSVLogger(name, log_dir=str(run_dir / "csv")))
    if cfg.logger in ("wandb", "both"):
        # offline unless the user has an API key: a run never blocks on the network
        offline = not os.environ.get("WANDB_API_KEY") or os.environ.get("WANDB_MODE") == "offline"
        loggers.append(WandbLogger(name, offline=offline, save_dir=str(run_dir), project="saint-torchrl",
                                   config=dataclasses.asdict(cfg), log_env_packages=False))
    return loggers


# what may differ between a run and its resumption
RESUME_FREE = {"total_frames", "resume", "progress", "logger", "out_dir", "checkpoint_frames", "torch_threads",
               "workers", "frames_per_batch"}


def check_resumable(saved: dict, cfg: Config) -> None:
    changed = {k: (saved[k], v) for k, v in dataclasses.asdict(cfg).items()
               if k not in RESUME_FREE and k in saved and (tuple(saved[k]) if isinstance(saved[k], list) else saved[k]) != v}
    if changed:
        detail = ", ".join(f"{k}: {old!r} -> {new!r}" for k, (old, new) in changed.items())
        raise ValueError(f"--resume with a different configuration ({detail}); start a new run instead")


def train(cfg: Config) -> dict:
    cfg.validate()
    run_dir = cfg.run_dir()
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    env_kwargs = dict(scenario=cfg.scenario, penetration_rate=cfg.penetration_rate, merge_inflow=cfg.merge_inflow,
                      exit_inflow=cfg.exit_inflow, mainline_inflow=cfg.mainline_inflow,
                      decision_interval=cfg.decision_interval, episode_length=cfg.episode_length)
    make = functools.partial(make_env, cfg.method, alpha=cfg.alpha, beta=cfg.beta, zhu_threshold=cfg.zhu_threshold,
                             **env_kwargs)
    make(seed=cfg.seed).close()  # bad arguments fail here, before any SUMO or worker starts
    agents = make_agents(cfg.method, hidden=cfg.hidden, gamma=cfg.gamma, lr=cfg.lr,
                         target_update_episodes=cfg.target_update_episodes, eps_init=cfg.eps_init,
                         eps_end=cfg.eps_end, ttc_eps_decay=cfg.ttc_eps_decay, acc_eps_decay=cfg.acc_eps_decay,
                         ttc_period=cfg.ttc_period, zhu_threshold=cfg.zhu_threshold)
    buffers = {name: make_replay_buffer(cfg.buffer_size, cfg.batch_size) for name in agents.learners()}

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
        print(f"resumed from {checkpoint_path} at frame {frames} (episode {episodes})")

    def checkpoint() -> None:
        save_checkpoint(checkpoint_path, {
            "config": dataclasses.asdict(cfg), "frames": frames, "episodes": episodes,
            "agents": agents.state_dict(), "torch_rng": torch.get_rng_state(),
            "buffers": {name: buffer.state_dict() for name, buffer in buffers.items()},
            "updates_owed": updates_owed, "history": history,
            "wall_time_s": earlier_wall + time.perf_counter() - start,
        })

    remaining = cfg.total_frames - frames
    if remaining <= 0:
        print(f"{checkpoint_path} already holds {frames} frames >= total_frames: nothing to train")
        return json.loads((run_dir / "summary.json").read_text())
    loggers = make_loggers(cfg, run_dir)
    # a resumed run goes on with its seeds' next episodes (worker i: seed + 1_000_003 i)
    first_episode = episodes // cfg.workers
    if cfg.workers == 1:
        collector = Collector(make(seed=cfg.seed, first_episode=first_episode), agents.policy,
                              frames_per_batch=cfg.frames_per_batch, total_frames=remaining,
                              auto_register_policy_transforms=False)
    else:  # one SUMO per worker process, distinct seeds, synchronous batches
        makers = [functools.partial(make, seed=cfg.seed + 1_000_003 * i, first_episode=first_episode)
                  for i in range(cfg.workers)]
        collector = Collector(makers, agents.policy, backend="process", num_collectors=cfg.workers, sync=True,
                              frames_per_batch=cfg.frames_per_batch, total_frames=remaining)
    progress = tqdm(total=cfg.total_frames, initial=frames, desc=f"{cfg.method} {cfg.scenario}",
                    disable=not cfg.progress, unit="frame")
    start, last_checkpoint, first_frame = time.perf_counter(), frames, frames
    for data in collector:
        traffic = data.get(("next", "traffic"))
        metrics = {
            "near_collisions": traffic["near_collisions"].float().mean().item(),
            "collisions": traffic["collisions"].float().mean().item(),
            "mean_speed": traffic["mean_speed"].mean().item(),
            "mean_abs_accel": traffic["mean_abs_accel"].mean().item(),
            "mean_abs_jerk": traffic["mean_abs_jerk"].mean().item(),
        }
        data = data.exclude("traffic", ("next", "traffic"))
        acc_next_observation(data)
        buffers["acc"].extend(data.reshape(-1).select(*TRANSITION_KEYS["acc"]))
        if "ttc" in buffers:
            buffers["ttc"].extend(ttc_transitions(data, cfg.ttc_period, cfg.gamma))
        frames += data.numel()
        progress.update(data.numel())

        if len(buffers["acc"]) >= cfg.warmup_frames:  # no backlog of updates from the warm-up
            updates_owed += cfg.updates_per_frame * data.numel()
        losses = {name: [] for name in buffers}
        while updates_owed >= 1:
            updates_owed -= 1
            for name, (loss_module, optimizer, _, _) in agents.learners().items():
                loss = loss_module(buffers[name].sample())["loss"]
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                losses[name].append(loss.item())
        for name, (_, _, _, explore) in agents.learners().items():
            # epsilon decays per decision of that agent: the TTC agent decides every ttc_period
            explore.step(data.numel() // (cfg.ttc_period if name == "ttc" else 1))
        if cfg.workers > 1:
            collector.update_policy_weights_()  # new weights and epsilon to the worker processes

        done = data.get(("next", "done")).squeeze(-1)
        for _ in range(int(done.sum())):
            episodes += 1
            for _, (_, _, target, _) in agents.learners().items():
                target.step()  # copies the target every target_update_episodes episodes
        for name in agents.learners():
            metrics[f"{name}/eps"] = float(agents.learners()[name][3].eps)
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
            history.append({"frames": frames, "episodes": episodes,
                            **{k: v for k, v in metrics.items() if "episode_reward" in k}})
        if frames - last_checkpoint >= cfg.checkpoint_frames:
            checkpoint()
            last_checkpoint = frames
        progress.set_postfix(eps=f"{float(agents.acc_explore.eps):.2f}", speed=f"{metrics['mean_speed']:.1f}")
    progress.close()
    collector.shutdown()
    checkpoint()
    save_checkpoint(run_dir / "policy.pt", policy_state(agents, dataclasses.asdict(cfg), frames))
    wall = earlier_wall + time.perf_counter() - start
    summary = {"method": cfg.method, "scenario": cfg.scenario, "frames": frames, "episodes": episodes,
               "wall_time_s": wall, "run_dir": str(run_dir), "episode_rewards": history}
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    for log in loggers:
        if isinstance(log, WandbLogger):
            log.experiment.finish()
    return summary


def parse_config(argv=None, **defaults) -> Config:
    base = Config(**defaults)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for field in dataclasses.fields(Config):
        flag = f"--{field.name.replace('_', '-')}"
        default = getattr(base, field.name)
        if isinstance(default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        elif isinstance(default, tuple):
            parser.add_argument(flag, type=float, nargs=len(default), default=default)
        else:
            parser.add_argument(flag, type=type(default), default=default)
    args = vars(parser.parse_args(argv))
    return Config(**{k: tuple(v) if isinstance(v, list) else v for k, v in args.items()})


if __name__ == "__main__":
    result = train(parse_config())
    print(f"trained {result['method']} for {result['frames']} frames ({result['episodes']} episodes) "
          f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}")
