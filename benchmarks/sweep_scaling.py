"""Sweep scaling: runs per second of the evaluation harness with 1 worker and with 2.

The same runs (greedy SAINT-ACC, on-ramp, 20 % penetration, distinct seeds, full
420 s episodes) go through :func:`saint_torchrl.reproduction.run_sweep` twice, into fresh
results files: once in this process (1 worker), once with 2 worker processes (their
start-up and imports included). Also reports the per-run cost against the raw SUMO loop
of the same episode (same routes, SUMO seed and gaps; ``reference_loop.raw_episode``, in the
language of the env's backend).
The last line is ``ratio=<runs/s with 2 workers / runs/s with 1>`` (target >= 1.8).

    python benchmarks/sweep_scaling.py                 # 16 runs per setting
    python benchmarks/sweep_scaling.py --runs 4 --episode-length 60
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import torch
import tyro

from saint_torchrl import SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment import EPISODE_LENGTH, gap_of_action
from saint_torchrl.environment.sumo.reference_loop import raw_episode
from saint_torchrl.reproduction import RunSpec, make_policy, play_episode, run_sweep


@dataclasses.dataclass
class Config:
    checkpoint: str = "docs/results/saint-onramp-s0-policy.pt"  # the SAINT-ACC policy evaluated
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles
    episode_length: float = EPISODE_LENGTH  # s of simulated time per run
    runs: int = 16  # runs per worker setting
    seed: int = 20_000  # traffic seed of run 0
    backend: str = "process"  # "process" (a local pool) or "ray" (a local Ray cluster of 1, then 2 CPUs)


def raw_seconds(spec: RunSpec) -> float:
    """The raw SUMO loop of the run's episode, replaying its greedy SAINT-ACC gaps."""
    policy = make_policy("saint", spec.checkpoint)
    env = SumoHighwayEnv(**spec.env_kwargs())
    try:
        gaps = [gap_of_action(int(td["acc", "action"])) for td, _ in play_episode(env, policy)]
    finally:
        env.close()
    env = SumoHighwayEnv(**spec.env_kwargs())  # a fresh env: its next episode is the run's again
    try:
        route_file, sumo_seed = env.episode_inputs()
        return raw_episode(env.simulation, route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap)
    finally:
        env.close()


def main(args: Config) -> None:
    torch.set_num_threads(1)

    specs = [
        RunSpec.make(
            experiment="scaling",
            method="saint",
            scenario=args.scenario,
            x=0.0,
            run=i,
            seed=args.seed + i,
            checkpoint=args.checkpoint,
            penetration_rate=args.penetration_rate,
            episode_length=args.episode_length,
        )
        for i in range(args.runs)
    ]
    rates, per_run = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            rows = run_sweep(specs, Path(tmp) / f"results-{workers}.jsonl", workers=workers, backend=args.backend)
            wall = time.perf_counter() - start
            rates[workers] = len(rows) / wall
            per_run[workers] = sum(r["wall_s"] for r in rows.values()) / len(rows)
            print(
                f"{workers} worker(s): {len(rows)} runs in {wall:.1f} s = {rates[workers]:.3f} runs/s "
                f"(mean episode {per_run[workers]:.2f} s inside the worker)"
            )
    raw = raw_seconds(specs[0])
    print(
        f"raw SUMO loop of the run-0 episode: {raw:.2f} s; harness per run (1 worker): {per_run[1]:.2f} s "
        f"= {per_run[1] / raw:.2f} x raw"
    )
    print(f"ratio={rates[2] / rates[1]:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
