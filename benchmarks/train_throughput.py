"""Training throughput: frames/s of the SAINT-ACC recipes (DQN and PPO) against their env and bare SUMO.

All run on the same scenario and seed in one process: (a) bare SUMO, the same episodes straight
on the backend's copy of SUMO with no env around it (``reference_loop.raw_episode``, the floor); (b)
``env.rollout`` of random actions through the same transformed env (rewards included); (c) the
PPO recipe's training (its default batch and epochs); (d) the DQN recipe's training at the
paper's update ratio (one gradient step per agent per decision, batch 64), collected in this
process; (e) the same DQN training with ``async_collection`` (a worker process collects the
next batch while the learner updates). Every training is printed as train/rollout and as a
multiple of bare SUMO's time for its frames, figures that move less between machines than
frames/s do. With ``--repeats N`` every measurement runs N times in turn and the medians are
printed, each ratio the median of the repeats' own ratios: one run's figures move by 10 % between
runs on a quiet 2-core machine. The last line is the synchronous DQN recipe's
``ratio=<train/rollout>`` (targets, issue 28: >= 0.75 synchronous, >= 0.9 asynchronous on a 2-core
machine).

    python benchmarks/train_throughput.py
    python benchmarks/train_throughput.py --repeats 3     # the figures docs/guide/speed.md quotes
    python benchmarks/train_throughput.py --frames 2100 --no-ppo --no-asynchronous
    python benchmarks/train_throughput.py --fused-adam   # the option that changes the arithmetic
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable

import tyro


@dataclasses.dataclass
class Config:
    frames: int = 4200  # decisions per measurement (10 episodes; PPO: 5 batches of 840)
    seed: int = 3  # seeds the env and torch
    ppo: bool = True  # also time the PPO recipe's training
    asynchronous: bool = True  # also time the DQN training with async_collection
    fused_adam: bool = False  # train with Adam's fused kernel (TrainConfig.fused_adam: not the same bits)
    repeats: int = 1  # times every measurement runs, in turn; medians are printed (3 for figures to quote)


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
    if args.repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {args.repeats}")
    # torch-bound imports after tyro.cli: --help loads no torch
    import torch
    from torchrl.collectors import Collector

    from saint_torchrl.method import TrainConfig, make_env, train
    from saint_torchrl.method.ppo import PPOConfig, train_ppo
    from saint_torchrl.method.training import make_agents

    torch.set_num_threads(1)
    common = dict(total_frames=args.frames, seed=args.seed, logger="none", checkpoint_frames=10**9, progress=False)
    if args.fused_adam:  # named only when set: the benchmark also runs on code from before the setting
        common["fused_adam"] = True

    def bare() -> float:
        return args.frames / bare_seconds(make_env, args.frames, args.seed)

    def rollout() -> float:
        env = make_env("saint", seed=args.seed)
        torch.manual_seed(args.seed)
        start, done = time.perf_counter(), 0
        while done < args.frames:
            done += env.rollout(min(420, args.frames - done), break_when_any_done=False).numel()
        fps = done / (time.perf_counter() - start)
        env.close()
        return fps

    def collection() -> float:
        # the recipe's own collection with no update: its exploring policy through TorchRL's
        # collector, in batches of the recipe's size, over the same env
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
        fps = collected / (time.perf_counter() - start)
        collector.shutdown()
        env.close()
        return fps

    def training(run_training, config_class, **settings) -> Callable[[], float]:
        def measure() -> float:
            with tempfile.TemporaryDirectory() as out:
                run = run_training(config_class(out_dir=out, **common, **settings))
            return run["frames"] / run["wall_time_s"]

        return measure

    # warmup_frames=64: learning (1 update per agent per frame) starts almost at once
    measures: dict[str, Callable[[], float]] = {"bare": bare, "rollout": rollout, "collection": collection}
    if args.ppo:
        measures["ppo"] = training(train_ppo, PPOConfig)
    if args.asynchronous:
        measures["async"] = training(train, TrainConfig, warmup_frames=64, async_collection=True)
    measures["dqn"] = training(train, TrainConfig, warmup_frames=64)
    fps: dict[str, list[float]] = {name: [] for name in measures}
    for repeat in range(args.repeats):  # each repeat runs every measurement, so a drift in speed reaches all
        for name, measure in measures.items():
            fps[name].append(measure())
            print(f"repeat {repeat + 1}/{args.repeats}: {name} {fps[name][-1]:.1f} frames/s", flush=True)

    def median(values: list[float]) -> float:
        return statistics.median(values)

    def per_repeat(name: str, reference: str) -> float:
        """The median over repeats of the repeat's ratio: its figures, taken minutes apart, against each other."""
        return median([a / b for a, b in zip(fps[name], fps[reference])])

    spread = {name: f"{min(v):.1f}-{max(v):.1f}" for name, v in fps.items()}
    print(f"medians of {args.repeats} repeat(s), frames/s (min-max across repeats):")
    print(f"bare SUMO (the same episodes, no env): {median(fps['bare']):.1f} ({spread['bare']})")
    print(
        f"env rollout (random actions, rewards): {median(fps['rollout']):.1f} ({spread['rollout']}), "
        f"{per_repeat('bare', 'rollout'):.2f}x bare"
    )
    print(
        f"DQN recipe, collection only (no update): {median(fps['collection']):.1f} ({spread['collection']}), "
        f"{per_repeat('bare', 'collection'):.2f}x bare"
    )
    print(f"collect_ratio={per_repeat('collection', 'rollout'):.3f}")
    labels = {
        "ppo": ("SAINT-ACC PPO training (2 agents, default batch and epochs)", "ppo_ratio"),
        "async": ("SAINT-ACC DQN training, asynchronous collection", "async_ratio"),
        "dqn": ("SAINT-ACC DQN training (2 agents, 1 update/frame each)", "ratio"),
    }
    for name, (label, key) in labels.items():
        if name not in fps:
            continue
        print(
            f"{label}: {median(fps[name]):.1f} ({spread[name]}), {per_repeat('bare', name):.2f}x bare, "
            f"{per_repeat('collection', name):.2f}x collection-only"
        )
        print(
            f"{key}={per_repeat(name, 'rollout'):.3f} (train/rollout), "
            f"{per_repeat(name, 'collection'):.3f} (train/collection)"
        )


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
