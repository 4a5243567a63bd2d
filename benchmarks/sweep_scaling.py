"""Sweep scaling: runs per second of the evaluation harness with 1 worker and with 2.

The same runs (greedy SAINT-ACC, on-ramp, 20 % penetration, distinct seeds, full
420 s episodes) go through :func:`saint_torchrl.sweeps.run_sweep` twice, into fresh
results files: once in this process (1 worker), once with 2 worker processes (their
start-up and imports included). Also reports the per-run cost against the raw libsumo
loop of the same episode (same routes, SUMO seed and gaps; see env_overhead.py).
The last line is ``ratio=<runs/s with 2 workers / runs/s with 1>`` (target >= 1.8).

    python benchmarks/sweep_scaling.py                 # 16 runs per setting
    python benchmarks/sweep_scaling.py --runs 4 --episode-length 60
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from env_overhead import raw_episode  # noqa: E402

from saint_torchrl import SumoHighwayEnv  # noqa: E402
from saint_torchrl.evaluation import make_policy  # noqa: E402
from saint_torchrl.sweeps import RunSpec, run_sweep  # noqa: E402


def greedy_actions(spec: RunSpec) -> list[int]:
    """The gap actions of the run's greedy SAINT-ACC episode, for the raw loop to replay."""
    policy = make_policy("saint", spec.checkpoint)
    env = SumoHighwayEnv(**spec.env_kwargs())
    try:
        actions = []
        td = env.reset()
        with torch.no_grad():
            while True:
                td = env.step(policy(td))
                actions.append(int(td["acc", "action"]))
                if td["next", "done"].item():
                    break
                td = td["next"].exclude("traffic")
        return actions
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default="docs/results/saint-onramp-s0-policy.pt")
    parser.add_argument("--scenario", default="onramp")
    parser.add_argument("--penetration-rate", type=float, default=0.2)
    parser.add_argument("--episode-length", type=float, default=420.0)
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--seed", type=int, default=20_000)
    args = parser.parse_args()
    torch.set_num_threads(1)

    specs = [RunSpec.make(experiment="scaling", method="saint", scenario=args.scenario, x=0.0, run=i,
                          seed=args.seed + i, checkpoint=args.checkpoint, penetration_rate=args.penetration_rate,
                          episode_length=args.episode_length) for i in range(args.runs)]
    rates, per_run = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            rows = run_sweep(specs, Path(tmp) / f"results-{workers}.jsonl", workers=workers, progress=False)
            wall = time.perf_counter() - start
            rates[workers] = len(rows) / wall
            per_run[workers] = sum(r["wall_s"] for r in rows.values()) / len(rows)
            print(f"{workers} worker(s): {len(rows)} runs in {wall:.1f} s = {rates[workers]:.3f} runs/s "
                  f"(mean episode {per_run[workers]:.2f} s inside the worker)")
    actions = greedy_actions(specs[0])
    raw = raw_episode(args, args.seed, actions)
    print(f"raw libsumo loop of the run-0 episode: {raw:.2f} s; harness per run (1 worker): {per_run[1]:.2f} s "
          f"= {per_run[1] / raw:.2f} x raw")
    print(f"ratio={rates[2] / rates[1]:.3f}")


if __name__ == "__main__":
    main()
