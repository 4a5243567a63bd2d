"""Grid projection: how long the paper-scale reproduction grid takes on this machine.

Builds every run of the paper's experiments at ``--runs-per-point`` (paper: 200),
deduplicated as the harness does (a shared run, e.g. Base at penetration 0, runs
once), then times a sample: run 0 of every point and method, through
:func:`~saint_torchrl.reproduction.run_sweep` with ``--workers`` processes into a fresh
results file. Every point carries the same weight in the grid, so the sample's wall
time per run, times the grid's runs, projects the grid. Beside it, the projection for a
Ray cluster of ``--cluster-workers`` single-CPU workers from the measured cost of one run
inside a worker (perfect scaling: an optimistic bound, since this machine cannot measure
the cluster's scheduling overhead). Hours differ between machines for the same code, so
the projection is also printed in bare SUMO episodes measured in the same run (one default
on-ramp episode straight on the backend's simulation loop, no env around it): the grid costs
``projected_bare_episodes`` of them on this machine's workers. The last line is
``projected_hours=<h>`` (target < 4 on 2 workers).

    python benchmarks/grid_projection.py                     # the whole sample (~110 runs)
    python benchmarks/grid_projection.py --experiments latency interval
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import torch
import tyro

from saint_torchrl.reproduction import run_sweep
from saint_torchrl.reproduction.plan import SweepPlan, build_specs
from saint_torchrl.reproduction.sweep_plan import CURRENT_AGENTS


@dataclasses.dataclass
class Config:
    runs_per_point: int = 200  # the grid projected (paper: 200)
    workers: int = 2  # processes, one SUMO each
    experiments: tuple[str, ...] = ("all",)  # the paper's experiments, or some of them
    checkpoint_dir: str = CURRENT_AGENTS  # the agents evaluated (the current report's, as evaluate.py's)
    driver: str = ""  # the human drivers' calibration ("paper-regime", "v1"); empty: the plan's default
    cluster_workers: int = 16  # single-CPU workers of the Ray cluster projected beside this machine


def bare_episode_seconds(seed: int = 0) -> float:
    """One default on-ramp episode of bare SUMO (random gaps), no env around it: the unit of the projection."""
    import random

    from saint_torchrl.environment import SumoHighwayEnv
    from saint_torchrl.environment.actions import GAP_ACTIONS, gap_of_action
    from saint_torchrl.environment.sumo.reference_loop import raw_episode

    env = SumoHighwayEnv("onramp", seed=seed)
    try:
        route_file, sumo_seed = env.episode_inputs()
        generator = random.Random(seed)
        decisions = round(env.episode_length / env.decision_interval)
        gaps = [gap_of_action(generator.randrange(GAP_ACTIONS)) for _ in range(decisions)]
        return raw_episode(
            env.simulation, route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap, reads=False
        )
    finally:
        env.close()


def main(args: Config) -> None:
    torch.set_num_threads(1)
    driver = {"driver": args.driver} if args.driver else {}
    plan = SweepPlan(
        experiments=args.experiments, runs=args.runs_per_point, checkpoint_dir=args.checkpoint_dir, **driver
    )
    grid = {spec.run_id: spec for _, specs in build_specs(plan).values() for spec in specs}
    sample = {run_id: spec for run_id, spec in grid.items() if spec.run == 0}
    print(f"grid: {len(grid)} distinct runs at {args.runs_per_point} per point; sample: {len(sample)} (run 0 of each)")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        rows = run_sweep(list(sample.values()), Path(tmp) / "results.jsonl", workers=args.workers)
        wall = time.perf_counter() - start
    per_run = wall / len(rows)
    inside = sum(row["wall_s"] for row in rows.values()) / len(rows)
    print(
        f"sample: {len(rows)} runs in {wall:.1f} s on {args.workers} worker(s) = {per_run:.3f} s per run "
        f"(mean episode {inside:.2f} s inside a worker)"
    )
    cluster_hours = len(grid) * inside / args.cluster_workers / 3600
    print(
        f"Ray cluster of {args.cluster_workers} single-CPU workers: {cluster_hours:.2f} h "
        f"({len(grid)} runs x {inside:.2f} s per run inside a worker / {args.cluster_workers}, perfect scaling)"
    )
    bare = bare_episode_seconds()
    print(
        f"bare SUMO episode (default on-ramp, this run): {bare:.2f} s; a sweep run costs {per_run / bare:.2f} of "
        f"them on {args.workers} worker(s), {inside / bare:.2f} inside one"
    )
    print(f"projected_bare_episodes={len(grid) * per_run / bare:.0f}")
    print(f"projected_hours={len(grid) * per_run / 3600:.2f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
