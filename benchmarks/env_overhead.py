"""Env overhead: ``env.rollout`` of a full episode versus a raw libsumo loop, same run.

The raw loop drives the same scenario, route file, SUMO seed and action sequence:
it advances the same sub-steps, applies the same gaps, and reads the same variables
the env needs (per-vehicle subscriptions, departures/arrivals, collisions). The env
additionally turns them into tensors and measures. Repeats alternate the two; the
last line is ``ratio=<env/raw>`` of the medians (target <= 1.15). Also times the env
over TraCI.

    python benchmarks/env_overhead.py                  # full 420 s episodes, 3 repeats
    python benchmarks/env_overhead.py --episode-length 60 --repeats 1 --traci-repeats 0
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import torch
import tyro

from saint_torchrl import SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment import EPISODE_LENGTH, gap_of_action


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles
    episode_length: float = EPISODE_LENGTH  # s of simulated time
    repeats: int = 3  # env/raw pairs; the ratio is of the medians
    traci_repeats: int = 1  # env episodes over TraCI (0: none)
    seed: int = 7  # traffic seed of every repeat


def env_episode(args: Config, backend: str, seed: int) -> tuple[float, list[int], int]:
    env = SumoHighwayEnv(
        args.scenario,
        penetration_rate=args.penetration_rate,
        seed=seed,
        episode_length=args.episode_length,
        backend=backend,
    )
    try:
        torch.manual_seed(seed)
        start = time.perf_counter()
        td = env.rollout(100_000)
        elapsed = time.perf_counter() - start
        steps = td.shape[0]
    finally:
        env.close()
    return elapsed, td["acc", "action"].tolist(), steps


def raw_episode(args: Config, seed: int, actions: list[int]) -> float:
    """The same episode straight on libsumo: what the env cannot avoid doing."""
    env = SumoHighwayEnv(
        args.scenario, penetration_rate=args.penetration_rate, seed=seed, episode_length=args.episode_length
    )
    try:
        route_file, sumo_seed = env.episode_inputs()
        return env.simulation.raw_episode(
            route_file, sumo_seed, [gap_of_action(a) for a in actions], env.steps_per_decision, env.initial_gap
        )
    finally:
        env.close()


def main(args: Config) -> None:
    import libsumo  # noqa: F401  (import cost is not per-episode cost)

    env_times, raw_times = [], []
    for repeat in range(args.repeats):
        elapsed, actions, steps = env_episode(args, "libsumo", args.seed)
        env_times.append(elapsed)
        raw_times.append(raw_episode(args, args.seed, actions))
        print(f"repeat {repeat}: env {env_times[-1]:.3f} s, raw {raw_times[-1]:.3f} s ({steps} decisions)")
    traci_times = [env_episode(args, "traci", args.seed)[0] for _ in range(args.traci_repeats)]
    env_median, raw_median = statistics.median(env_times), statistics.median(raw_times)
    print(f"scenario={args.scenario} penetration={args.penetration_rate} episode={args.episode_length:g} s")
    print(f"raw libsumo loop median: {raw_median:.3f} s")
    print(f"env.rollout libsumo median: {env_median:.3f} s")
    if traci_times:
        traci_median = statistics.median(traci_times)
        print(f"env.rollout traci median: {traci_median:.3f} s (traci/libsumo = {traci_median / env_median:.2f})")
    print(f"ratio={env_median / raw_median:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
