"""Soak: many resets in one process, resident memory growth reported.

Each reset writes a route file and reloads SUMO (``load``), then runs a few decisions
so vehicles are admitted, subscribed and released. Prints RSS after a warm-up and at
the end; the last line is ``rss_growth_mb=<MB>`` (target < 50 MB over 1000 resets).

    python benchmarks/soak_resets.py                 # 1000 resets
    python benchmarks/soak_resets.py --resets 100
"""
from __future__ import annotations

import argparse
import time

import psutil
import torch

from saint_torchrl import SumoHighwayEnv


def rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resets", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=3, help="decisions per episode")
    parser.add_argument("--warmup", type=int, default=20, help="resets before the baseline RSS")
    parser.add_argument("--backend", default="libsumo")
    args = parser.parse_args()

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
                print(f"{i + 1} resets: rss={rss_mb():.1f} MB, {(time.perf_counter() - start) / (i + 1) * 1000:.1f} ms/reset")
    finally:
        env.close()
    final = rss_mb()
    print(f"resets={args.resets} final rss={final:.1f} MB")
    print(f"rss_growth_mb={final - (baseline or final):.1f}")


if __name__ == "__main__":
    main()
