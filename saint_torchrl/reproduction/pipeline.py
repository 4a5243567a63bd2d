"""A reproduction sweep from plan to files: runs, statistics, figures, run info.

:func:`run_plan` is what ``recipes/evaluate.py`` runs: it builds the plan's runs
(everything checked before the first simulation), runs those not yet in
``results.jsonl`` (resumable), and writes ``summary.csv`` (mean and 95 % bootstrap CI
per point, method and metric), ``gains.csv`` (paired gains of SAINT-ACC over every other
method), ``figures/*.png`` and ``run_info.json`` into the plan's ``out_dir``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch

from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.manifest import read_manifest
from saint_torchrl.method.checkpoints import training_caveat
from saint_torchrl.method.policy_file import PolicyFile
from saint_torchrl.method.runs import ProgressFactory
from saint_torchrl.reproduction.bootstrap import GAIN_COLUMNS, SUMMARY_COLUMNS, paired_gains, summarize
from saint_torchrl.reproduction.evaluation import (
    COST_METRICS,
    METRICS,
    SEVERITY_METRICS,
    SURROGATE_GROUP_METRICS,
    SURROGATE_METRICS,
    make_policy,
)
from saint_torchrl.reproduction.figures import plot_latency_cdf, plot_spacetime, write_figures
from saint_torchrl.reproduction.plan import Agent, Points, SweepPlan, build_specs, find_checkpoint, points_of, runs_here
from saint_torchrl.reproduction.results_file import HARNESS_VERSION, failures_path, load_results, manifest_path
from saint_torchrl.reproduction.sweeps import RunSpec, run_sweep
from saint_torchrl.reproduction.trajectories import record_trajectories

__all__ = ["run_plan", "write_csv"]

logger = logging.getLogger(__name__)


def write_csv(path: Path, rows: list[dict], columns: Sequence[str]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def metrics_of(points: Points) -> tuple[str, ...]:
    """:data:`METRICS`, and the severity split where every run of the experiment has it (older rows have not)."""
    rows = [row for point in points.values() for row in point]
    optional = (*SEVERITY_METRICS, *SURROGATE_METRICS, *SURROGATE_GROUP_METRICS, *COST_METRICS)
    return METRICS + tuple(metric for metric in optional if rows and all(metric in row for row in rows))


def run_plan(
    cfg: SweepPlan, progress: ProgressFactory | None = None, *, policies: Mapping[str, Agent] | None = None
) -> dict:
    """Runs the plan's sweep (resuming), then writes its statistics, figures and run info.

    Args:
        cfg: the sweep.
        progress: makes the progress bar (e.g. ``tqdm``).
        policies: agents of one's own beside ``cfg.agent``, name -> a Python policy or a
            trained run's path (:func:`~saint_torchrl.reproduction.plan.build_specs`): each is
            a method of its own, with its paired gains over every other method. A Python
            policy runs in this process (one worker).

    Returns ``summary`` and ``gains`` (the rows of ``summary.csv`` and ``gains.csv``),
    the written ``figures``, the run ``info`` and ``caveats``: method -> (its trained file,
    why it is barely trained or not at all) for every method whose agents took fewer than
    :data:`~saint_torchrl.method.checkpoints.FEW_UPDATES` gradient steps (warned of once, before the sweep).
    """
    built = build_specs(cfg, policies)  # everything that can be wrong is checked before the first simulation
    all_specs = [spec for _, specs in built.values() for spec in specs]
    caveats = undertrained_methods(all_specs)
    for method, (checkpoint, caveat) in caveats.items():  # once per method, before the sweep's bar
        logger.warning("warning: %s (%s): %s", method, checkpoint, caveat)
    out_dir = Path(cfg.out_dir)
    figures_dir = out_dir / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    results_file = out_dir / "results.jsonl"
    done = load_results(results_file)
    stale = next((r for r in done.values() if not set(METRICS) <= set(r)), None)
    if stale is not None:
        raise ValueError(
            f"{results_file} holds runs without the metrics {sorted(set(METRICS) - set(stale))} "
            f"(written before they were added to HARNESS_VERSION {HARNESS_VERSION}): use a new --out-dir"
        )
    if cfg.summarize_only:
        rows = {s.run_id: done[s.run_id] for s in all_specs if s.run_id in done}
        if not rows:
            raise ValueError(
                f"none of the {len(all_specs)} runs of this configuration is in {results_file}: "
                f"give the grid, --runs and checkpoints of the sweep that wrote it"
            )
    else:
        rows = run_sweep(
            all_specs,
            results_file,
            workers=1 if runs_here(all_specs) else cfg.workers or None,  # a Python policy exists here only
            progress=progress if cfg.progress else None,
            backend=cfg.backend,
            ray_address=cfg.ray_address or None,
            manifest={"config": dataclasses.asdict(cfg), "agents": trained_agents(all_specs)},
        )
    sweep_wall = time.perf_counter() - start

    summary, gains, figures = [], [], []
    for experiment, specs in built.values():
        points = points_of(specs, rows)
        metrics = metrics_of(points)
        summary += summarize(points, metrics, experiment=experiment.name)
        if "saint" in experiment.methods and len(experiment.methods) > 1:
            gains += paired_gains(points, metrics, experiment=experiment.name)
        for agent in experiment.agents if len(experiment.methods) > 1 else ():  # one's own: its gains too
            gains += paired_gains(points, metrics, method=agent, experiment=experiment.name)
        if experiment.keep_latencies:
            latencies = {
                m: [v for (x, method), rs in points.items() if method == m for r in rs for v in r["latencies_ms"]]
                for m in experiment.methods
            }
            if all(latencies.values()):
                figures.append(plot_latency_cdf(latencies, figures_dir / "fig_latency_cdf.png"))
    write_csv(out_dir / "summary.csv", summary, SUMMARY_COLUMNS)
    write_csv(out_dir / "gains.csv", gains, GAIN_COLUMNS)
    figures += write_figures(summary, figures_dir)
    if cfg.spacetime and not cfg.summarize_only:
        figures.append(spacetime(cfg, figures_dir / "fig_spacetime.png"))
    logger.info("wrote %d figures to %s", len(figures), figures_dir)  # every figure written, counted once

    unique = {s.run_id: rows[s.run_id] for s in all_specs if s.run_id in rows}
    info = {
        "config": dataclasses.asdict(cfg),
        "runs_total": len(unique),
        "runs_missing": len({s.run_id for s in all_specs}) - len(unique),
        "sweep_wall_s": sweep_wall,
        "mean_run_wall_s": sum(r["wall_s"] for r in unique.values()) / max(len(unique), 1),
        "torch": torch.__version__,
        # what reproduces the results (versions, commit, seeds, settings): written by run_sweep before its runs
        "manifest_file": manifest_path(results_file).name,
        "manifest": read_manifest(manifest_path(results_file)),
    }
    failed = failures_path(results_file)
    if not cfg.summarize_only and failed.is_file():  # runs that failed twice: named, never rows
        info["runs_failed"] = [json.loads(line) for line in failed.read_text().splitlines() if line.strip()]
    if not cfg.summarize_only:  # run_info describes sweeps
        (out_dir / "run_info.json").write_text(json.dumps(info, indent=1))
    logger.info("%d runs (%.0f s for the ones not already done); results in %s", len(unique), sweep_wall, out_dir)
    return {"summary": summary, "gains": gains, "figures": figures, "info": info, "caveats": caveats}


def undertrained_methods(specs: Sequence[RunSpec]) -> dict[str, tuple[str, str]]:
    """method -> (a trained file of it, why it is barely trained) for the methods whose agents took few steps.

    Reads each trained file once (a policy file is a few KB); a file written before the
    gradient steps were counted has no caveat (its count is unknown, not small).
    """
    caveats: dict[str, tuple[str, str]] = {}
    checked: dict[str, str | None] = {}
    for spec in specs:
        if not spec.checkpoint or spec.method in caveats:
            continue
        if spec.checkpoint not in checked:
            checked[spec.checkpoint] = training_caveat(PolicyFile.read(spec.checkpoint).updates)
        caveat = checked[spec.checkpoint]
        if caveat is not None:
            caveats[spec.method] = (spec.checkpoint, caveat)
    return caveats


def trained_agents(specs: Sequence[RunSpec]) -> dict[str, dict]:
    """checkpoint -> how its agents were trained: the run's config (readings, calibration, seeds) and setup.

    The setup (package, commit, SUMO, libraries) is the one the training's manifest recorded
    in the file; files written before runs had a manifest have the config alone.
    """
    agents = {}
    for checkpoint in sorted({spec.checkpoint for spec in specs if spec.checkpoint}):
        run = PolicyFile.read(checkpoint)
        trained = run.state.get("manifest") or {}
        setup = {key: trained[key] for key in ("package", "git", "sumo", "libraries") if key in trained}
        agents[checkpoint] = {"config": run.config, **setup}
    return agents


def spacetime(cfg: SweepPlan, path: Path) -> Path:
    """Base against SAINT-ACC on the on-ramp, one traffic seed: the space-time diagram."""
    trajectories = {}
    for method in ("base", "saint"):
        policy = make_policy(method, find_checkpoint(cfg, "saint", "onramp") if method == "saint" else None)
        rate = 0.0 if method == "base" else cfg.spacetime_penetration_rate
        env = SumoHighwayEnv(
            "onramp",
            penetration_rate=rate,
            seed=cfg.spacetime_seed,
            merge_inflow=cfg.merge_inflow,
            episode_length=cfg.episode_length,
            driver=cfg.driver,
            acc_vehicle=cfg.acc_vehicle,
            step_length=cfg.step_length,
        )
        try:
            trajectories[method] = record_trajectories(env, policy)
        finally:
            env.close()
    return plot_spacetime(trajectories, path)
