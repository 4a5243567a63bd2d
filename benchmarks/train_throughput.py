"""Training throughput: frames/s of the SAINT-ACC recipes (DQN and PPO) versus a pure env rollout.

All run on the same scenario and seed in one process: (a) ``env.rollout`` of random
actions through the same transformed env (rewards included), (b) the DQN recipe's training
loop at the paper's update ratio (one gradient step per agent per decision, batch 64),
(c) the PPO recipe's (its default batch and epochs). Each training's train/rollout is
printed; the last line is the DQN recipe's, ``ratio=<train/rollout>`` (target >= 0.75, issue 28).

    python benchmarks/train_throughput.py
    python benchmarks/train_throughput.py --frames 2100 --no-ppo
    python benchmarks/train_throughput.py --fused-adam   # the option that changes the arithmetic
"""

from __future__ import annotations

import dataclasses
import tempfile
import time

import tyro


@dataclasses.dataclass
class Config:
    frames: int = 4200  # decisions per measurement (10 episodes; PPO: 5 batches of 840)
    seed: int = 3  # seeds the env and torch
    ppo: bool = True  # also time the PPO recipe's training
    fused_adam: bool = False  # train with Adam's fused kernel (TrainConfig.fused_adam: not the same bits)


def main(args: Config) -> None:
    # torch-bound imports after tyro.cli: --help loads no torch
    import torch

    from saint_torchrl.method import TrainConfig, make_env, train
    from saint_torchrl.method.ppo import PPOConfig, train_ppo

    torch.set_num_threads(1)

    env = make_env("saint", seed=args.seed)
    torch.manual_seed(args.seed)
    start = time.perf_counter()
    done = 0
    while done < args.frames:
        done += env.rollout(min(420, args.frames - done), break_when_any_done=False).numel()
    rollout_fps = done / (time.perf_counter() - start)
    env.close()
    print(f"env rollout (random actions, rewards): {rollout_fps:.1f} frames/s")

    common = dict(total_frames=args.frames, seed=args.seed, logger="none", checkpoint_frames=10**9, progress=False)
    if args.fused_adam:  # named only when set: the benchmark also runs on code from before the setting
        common["fused_adam"] = True
    if args.ppo:
        with tempfile.TemporaryDirectory() as out:
            run = train_ppo(PPOConfig(out_dir=out, **common))
        ppo_fps = run["frames"] / run["wall_time_s"]
        print(f"SAINT-ACC PPO training (2 agents, default batch and epochs): {ppo_fps:.1f} frames/s")
        print(f"ppo_ratio={ppo_fps / rollout_fps:.3f}")

    with tempfile.TemporaryDirectory() as out:
        # warmup_frames=64: learning (1 update per agent per frame) starts almost at once
        run = train(TrainConfig(out_dir=out, warmup_frames=64, **common))
    train_fps = run["frames"] / run["wall_time_s"]
    print(f"SAINT-ACC DQN training (2 agents, 1 update/frame each): {train_fps:.1f} frames/s")
    print(f"ratio={train_fps / rollout_fps:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
