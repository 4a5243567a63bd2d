"""Soak: many resets in one process, resident memory growth reported.

Each reset writes a route file and reloads SUMO (``load``), then runs a few decisions
so vehicles are admitted, subscribed and released. Prints RSS after a warm-up and at
the end; the last line is ``rss_growth_mb=<MB>`` (target < 50 MB over 1000 resets).

    python benchmarks/soak_resets.py                 # 1000 resets
    python benchmarks/soak_resets.py --resets 100
"""

from __future__ import annotations

import dataclasses
import time

import psutil
import torch
import tyro

from saint_torchrl import SumoHighwayEnv


@dataclasses.dataclass
class Config:
    resets: int = 1000  # episodes started in one process
    steps: int = 3  # decisions per episode
    warmup: int = 20  # resets before the baseline RSS
    backend: str = "libsumo"  # "libsumo" or "traci"


def rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


def main(args: Config) -> None:

    env = SumoHighwayEnv("onramp", seed=0, backend=args.backend, episode_length=float(args.steps))
    torch.manual_seed(0)
    start = time.perf_counter()
    baseline = None
    try:
        for i in range(args.resets):
            env.rollout(args.steps)
            if i + 1 == args.warmup:
                baseline = rss_mb()
                print(f"after {args.warmup} resets: rss={baseline:.1f} MB")
            if (i + 1) % 100 == 0:
                per_reset = (time.perf_counter() - start) / (i + 1) * 1000
                print(f"{i + 1} resets: rss={rss_mb():.1f} MB, {per_reset:.1f} ms/reset")
    finally:
        env.close()
    final = rss_mb()
    print(f"resets={args.resets} final rss={final:.1f} MB")
    print(f"rss_growth_mb={final - (baseline or final):.1f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
