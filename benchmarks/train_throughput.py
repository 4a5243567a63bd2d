"""Training throughput: frames/s of the SAINT-ACC recipe versus a pure env rollout.

Both run on the same scenario and seed in one process: (a) ``env.rollout`` of random
actions through the same transformed env (rewards included), (b) the recipe's training
loop at the paper's update ratio (one gradient step per agent per decision, batch 64).
The last line is ``ratio=<train/rollout>`` (target >= 0.5).

    python benchmarks/train_throughput.py
    python benchmarks/train_throughput.py --frames 2100
"""

from __future__ import annotations

import dataclasses
import tempfile
import time

import torch
import tyro

from saint_torchrl.method import TrainConfig, make_env, train


@dataclasses.dataclass
class Config:
    frames: int = 4200  # decisions per measurement (10 episodes)
    seed: int = 3  # seeds the env and torch


def main(args: Config) -> None:
    torch.set_num_threads(1)

    env = make_env("saint", seed=args.seed)
    torch.manual_seed(args.seed)
    start = time.perf_counter()
    done = 0
    while done < args.frames:
        done += env.rollout(min(420, args.frames - done), break_when_any_done=False).numel()
    rollout_fps = done / (time.perf_counter() - start)
    env.close()

    with tempfile.TemporaryDirectory() as out:
        # warmup_frames=64: learning (1 update per agent per frame) starts almost at once
        run = train(
            TrainConfig(
                total_frames=args.frames,
                seed=args.seed,
                out_dir=out,
                logger="none",
                warmup_frames=64,
                checkpoint_frames=10**9,
            )
        )
    train_fps = run["frames"] / run["wall_time_s"]
    print(f"env rollout (random actions, rewards): {rollout_fps:.1f} frames/s")
    print(f"SAINT-ACC training (2 agents, 1 update/frame each): {train_fps:.1f} frames/s")
    print(f"ratio={train_fps / rollout_fps:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
