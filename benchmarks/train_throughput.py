"""Training throughput: frames/s of the SAINT-ACC recipes (DQN and PPO) against their env and bare SUMO.

All run on the same scenario and seed in one process: (a) bare SUMO, the same episodes straight
on the backend's copy of SUMO with no env around it (``reference_loop.raw_episode``, the floor); (b)
``env.rollout`` of random actions through the same transformed env (rewards included); (c) the
PPO recipe's training (its default batch and epochs); (d) the DQN recipe's training at the
paper's update ratio (one gradient step per agent per decision, batch 64), collected in this
process; (e) the same DQN training with ``async_collection`` (a worker process collects the
next batch while the learner updates). Every training is printed as train/rollout and as a
multiple of bare SUMO's time for its frames, figures that move less between machines than
frames/s do. The last line is the synchronous DQN recipe's ``ratio=<train/rollout>`` (targets,
issue 28: >= 0.75 synchronous, >= 0.9 asynchronous on a 2-core machine).

    python benchmarks/train_throughput.py
    python benchmarks/train_throughput.py --frames 2100 --no-ppo --no-asynchronous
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
    asynchronous: bool = True  # also time the DQN training with async_collection
    fused_adam: bool = False  # train with Adam's fused kernel (TrainConfig.fused_adam: not the same bits)


def bare_seconds(make_env, frames: int, seed: int) -> float:
    """Seconds bare SUMO takes for ``frames`` decisions: the env's own episodes, no env around them."""
    import random

    from saint_torchrl.environment.actions import GAP_ACTIONS, gap_of_action
    from saint_torchrl.environment.sumo.reference_loop import raw_episode

    generator = random.Random(seed)
    seconds, done, episode = 0.0, 0, 0
    while done < frames:
        env = make_env("saint", seed=seed, first_episode=episode).base_env
        try:
            route_file, sumo_seed = env.episode_inputs()
            n = min(round(env.episode_length / env.decision_interval), frames - done)
            gaps = [gap_of_action(generator.randrange(GAP_ACTIONS)) for _ in range(n)]
            seconds += raw_episode(
                env.simulation, route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap, reads=False
            )
        finally:
            env.close()
        done, episode = done + n, episode + 1
    return seconds


def main(args: Config) -> None:
    # torch-bound imports after tyro.cli: --help loads no torch
    import torch
    from torchrl.collectors import Collector

    from saint_torchrl.method import TrainConfig, make_env, train
    from saint_torchrl.method.ppo import PPOConfig, train_ppo
    from saint_torchrl.method.training import make_agents

    torch.set_num_threads(1)

    bare_fps = args.frames / bare_seconds(make_env, args.frames, args.seed)
    print(f"bare SUMO (the same episodes, no env): {bare_fps:.1f} frames/s")
    env = make_env("saint", seed=args.seed)
    torch.manual_seed(args.seed)
    start = time.perf_counter()
    done = 0
    while done < args.frames:
        done += env.rollout(min(420, args.frames - done), break_when_any_done=False).numel()
    rollout_fps = done / (time.perf_counter() - start)
    env.close()
    print(f"env rollout (random actions, rewards): {rollout_fps:.1f} frames/s, {bare_fps / rollout_fps:.2f}x bare")

    def report(name: str, fps: float, key: str) -> None:
        print(f"{name}: {fps:.1f} frames/s, {bare_fps / fps:.2f}x bare, {collect_fps / fps:.2f}x collection-only")
        print(f"{key}={fps / rollout_fps:.3f} (train/rollout), {fps / collect_fps:.3f} (train/collection)")

    common = dict(total_frames=args.frames, seed=args.seed, logger="none", checkpoint_frames=10**9, progress=False)
    if args.fused_adam:  # named only when set: the benchmark also runs on code from before the setting
        common["fused_adam"] = True
    # the recipe's own collection with no update: its exploring policy through TorchRL's collector,
    # in batches of the recipe's size, over the same env
    cfg = TrainConfig(seed=args.seed)
    torch.manual_seed(args.seed)
    agents = make_agents(cfg.method, cfg.agent, **cfg.hierarchy())
    env = make_env(cfg.method, seed=args.seed)
    collector = Collector(
        env,
        agents.policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=args.frames,
        auto_register_policy_transforms=False,
    )
    start = time.perf_counter()
    collected = sum(batch.numel() for batch in collector)
    collect_fps = collected / (time.perf_counter() - start)
    collector.shutdown()
    env.close()
    print(f"DQN recipe, collection only (no update): {collect_fps:.1f} frames/s, {bare_fps / collect_fps:.2f}x bare")
    print(f"collect_ratio={collect_fps / rollout_fps:.3f}")
    if args.ppo:
        with tempfile.TemporaryDirectory() as out:
            run = train_ppo(PPOConfig(out_dir=out, **common))
        ppo_fps = run["frames"] / run["wall_time_s"]
        report("SAINT-ACC PPO training (2 agents, default batch and epochs)", ppo_fps, "ppo_ratio")
    # warmup_frames=64: learning (1 update per agent per frame) starts almost at once
    if args.asynchronous:
        with tempfile.TemporaryDirectory() as out:
            run = train(TrainConfig(out_dir=out, warmup_frames=64, async_collection=True, **common))
        report("SAINT-ACC DQN training, asynchronous collection", run["frames"] / run["wall_time_s"], "async_ratio")
    with tempfile.TemporaryDirectory() as out:
        run = train(TrainConfig(out_dir=out, warmup_frames=64, **common))
    report("SAINT-ACC DQN training (2 agents, 1 update/frame each)", run["frames"] / run["wall_time_s"], "ratio")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
