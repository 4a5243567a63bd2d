"""Reproduce the paper's experiments: sweep, statistics, figures.

    python recipes/evaluate.py                                   # every experiment, 10 runs / point
    python recipes/evaluate.py --experiments penetration_on --runs 200
    python recipes/evaluate.py --experiments merging exiting --workers 2 --out-dir results/density

Every hyperparameter is a field of ``Config`` below and a flag of the same name.
Methods are evaluated greedily from the checkpoints in ``checkpoint_dir``
(``<agent>-<scenario>-s<checkpoint_seed>-policy.pt``, or the run folder
``<agent>-<scenario>-s<checkpoint_seed>/`` that ``recipes/saint_acc.py`` writes).
Run ``i`` of every method and point uses traffic seed ``first_seed + i``.

``out_dir`` receives ``results.jsonl`` (one line per finished run, appended as runs
end: rerunning the same command skips them), ``summary.csv`` (mean and 95 % bootstrap
CI per point, method and metric), ``gains.csv`` (paired gains of SAINT-ACC over every
other method), ``figures/*.png`` (one per paper figure) and ``run_info.json``.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from saint_torchrl import SumoHighwayEnv  # noqa: E402
from saint_torchrl.evaluation import EVALUATION_METHODS, METRICS, make_policy  # noqa: E402
from saint_torchrl.experiments import EXPERIMENT_NAMES, paper_experiments  # noqa: E402
from saint_torchrl.figures import plot_latency_cdf, plot_spacetime, write_figures  # noqa: E402
from saint_torchrl.statistics import GAIN_COLUMNS, SUMMARY_COLUMNS, paired_gains, summarize  # noqa: E402
from saint_torchrl.sweeps import HARNESS_VERSION, load_results, run_sweep  # noqa: E402
from saint_torchrl.trajectories import record_trajectories  # noqa: E402


@dataclasses.dataclass
class Config:
    # what to run
    experiments: tuple = ("all",)     # names from saint_torchrl.experiments, or "all"
    methods: tuple = ("all",)         # keep only these methods in every experiment, or "all"
    runs: int = 10                    # runs per point and method (paper: 200)
    workers: int = 0                  # processes, one SUMO each; 0 = all cores
    first_seed: int = 10_000          # traffic seed of run 0 (training episodes come from seed 0)
    # the agents
    checkpoint_dir: str = "docs/results"
    checkpoint_seed: int = 0          # training seed in the checkpoint names
    # grids (paper section 5)
    penetration_rates: tuple = (0.05, 0.1, 0.2, 0.4, 0.8)
    merge_inflows: tuple = (200.0, 600.0, 1000.0, 1400.0, 1800.0)      # veh/h
    exit_inflows: tuple = (400.0, 800.0, 1200.0, 1600.0, 2000.0)       # veh/h
    decision_intervals: tuple = (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)        # s
    ttc_thresholds: tuple = tuple(float(t) for t in range(11))         # s, the motivation sweep
    # held settings where not swept (the agents' training settings)
    penetration_rate: float = 0.2
    merge_inflow: float = 1200.0      # veh/h
    exit_inflow: float = 1000.0       # veh/h
    episode_length: float = 420.0     # s (paper: 7 min)
    # the space-time diagram (Base vs SAINT-ACC, on-ramp)
    spacetime: bool = True
    spacetime_penetration_rate: float = 0.8
    spacetime_seed: int = 10_000
    # output
    out_dir: str = "results/paper"
    progress: bool = True
    summarize_only: bool = False      # no new runs: statistics and figures of the runs already done
                                      # (no space-time diagram: it is two new episodes)

    def selected(self) -> list[str]:
        names = EXPERIMENT_NAMES if "all" in self.experiments else self.experiments
        unknown = set(names) - set(EXPERIMENT_NAMES)
        if unknown:
            raise ValueError(f"experiments must be among {EXPERIMENT_NAMES} or 'all', got {sorted(unknown)}")
        return list(names)

    def keep_methods(self, experiment):
        unknown = set(self.methods) - {"all", *EVALUATION_METHODS}
        if unknown:
            raise ValueError(f"methods must be among {EVALUATION_METHODS} or 'all', got {sorted(unknown)}")
        if "all" in self.methods:
            return experiment
        methods = tuple(m for m in experiment.methods if m in self.methods)
        if not methods and "all" in self.experiments:
            return None  # "all experiments" means those that evaluate one of these methods
        if not methods:
            raise ValueError(f"methods={self.methods} leaves experiment {experiment.name!r} (methods "
                             f"{experiment.methods}) with none; drop it from experiments")
        return dataclasses.replace(experiment, methods=methods)


def parse_config(argv=None) -> Config:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for field in dataclasses.fields(Config):
        flag, default = f"--{field.name.replace('_', '-')}", getattr(Config(), field.name)
        if isinstance(default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        elif isinstance(default, tuple):
            parser.add_argument(flag, type=type(default[0]), nargs="+", default=default)
        else:
            parser.add_argument(flag, type=type(default), default=default)
    return Config(**{k: tuple(v) if isinstance(v, list) else v for k, v in vars(parser.parse_args(argv)).items()})


def find_checkpoint(cfg: Config, agent: str, scenario: str) -> Path:
    stem = f"{agent}-{scenario}-s{cfg.checkpoint_seed}"
    candidates = [Path(cfg.checkpoint_dir) / f"{stem}-policy.pt", Path(cfg.checkpoint_dir) / stem / "policy.pt"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(
        f"no {agent} checkpoint for the {scenario} in {cfg.checkpoint_dir} (looked for "
        f"{', '.join(str(c) for c in candidates)}); train one with "
        f"`python recipes/saint_acc.py --method {agent} --scenario {scenario} --seed {cfg.checkpoint_seed}`")


def write_csv(path: Path, rows: list[dict], columns) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def build_specs(cfg: Config) -> dict[str, tuple]:
    """experiment name -> (Experiment, its RunSpecs); raises on any bad setting, simulating nothing."""
    experiments = paper_experiments(
        penetration_rates=cfg.penetration_rates, merge_inflows=cfg.merge_inflows, exit_inflows=cfg.exit_inflows,
        decision_intervals=cfg.decision_intervals, ttc_thresholds=cfg.ttc_thresholds,
        penetration_rate=cfg.penetration_rate, merge_inflow=cfg.merge_inflow, exit_inflow=cfg.exit_inflow,
        episode_length=cfg.episode_length)
    if cfg.workers < 0:
        raise ValueError(f"workers must be >= 0 (0: all cores), got {cfg.workers}")
    built = {}
    for name in cfg.selected():
        experiment = cfg.keep_methods(experiments[name])
        if experiment is None:
            continue
        experiment.validate(cfg.runs)
        checkpoints = {agent: str(find_checkpoint(cfg, agent, scenario))
                       for agent, scenario in experiment.checkpoints_needed()}
        built[name] = (experiment, experiment.run_specs(cfg.runs, checkpoints, first_seed=cfg.first_seed))
    if not built:
        raise ValueError(f"methods={cfg.methods} leaves no experiment to run")
    return built


def points_of(specs, rows: dict[str, dict]) -> dict[tuple[float, str], list[dict]]:
    """(x, method) -> the rows of that point's finished runs, in run order."""
    points: dict = {}
    for spec in specs:
        if spec.run_id in rows:
            points.setdefault((spec.x, spec.method), []).append(rows[spec.run_id])
    return points


def main(cfg: Config) -> dict:
    built = build_specs(cfg)  # everything that can be wrong is checked before the first simulation
    out_dir = Path(cfg.out_dir)
    figures_dir = out_dir / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    all_specs = [spec for _, specs in built.values() for spec in specs]
    results_file = out_dir / "results.jsonl"
    done = load_results(results_file)
    stale = next((r for r in done.values() if not set(METRICS) <= set(r)), None)
    if stale is not None:
        raise ValueError(f"{results_file} holds runs without the metrics {sorted(set(METRICS) - set(stale))} "
                         f"(written before they were added to HARNESS_VERSION {HARNESS_VERSION}): use a new --out-dir")
    if cfg.summarize_only:
        rows = {s.run_id: done[s.run_id] for s in all_specs if s.run_id in done}
        if not rows:
            raise ValueError(f"none of the {len(all_specs)} runs of this configuration is in {results_file}: "
                             f"give the grid, --runs and checkpoints of the sweep that wrote it")
    else:
        rows = run_sweep(all_specs, results_file, workers=cfg.workers or None, progress=cfg.progress)
    sweep_wall = time.perf_counter() - start

    summary, gains = [], []
    for experiment, specs in built.values():
        points = points_of(specs, rows)
        summary += summarize(points, METRICS, experiment=experiment.name)
        if "saint" in experiment.methods and len(experiment.methods) > 1:
            gains += paired_gains(points, METRICS, experiment=experiment.name)
        if experiment.keep_latencies:
            latencies = {m: [v for (x, method), rs in points.items() if method == m for r in rs
                             for v in r["latencies_ms"]] for m in experiment.methods}
            if all(latencies.values()):
                plot_latency_cdf(latencies, figures_dir / "fig_latency_cdf.png")
    write_csv(out_dir / "summary.csv", summary, SUMMARY_COLUMNS)
    write_csv(out_dir / "gains.csv", gains, GAIN_COLUMNS)
    figures = write_figures(summary, figures_dir)
    if cfg.spacetime and not cfg.summarize_only:
        figures.append(spacetime(cfg, figures_dir / "fig_spacetime.png"))

    unique = {s.run_id: rows[s.run_id] for s in all_specs if s.run_id in rows}
    info = {"config": dataclasses.asdict(cfg), "runs_total": len(unique),
            "runs_missing": len({s.run_id for s in all_specs}) - len(unique), "sweep_wall_s": sweep_wall,
            "mean_run_wall_s": sum(r["wall_s"] for r in unique.values()) / max(len(unique), 1),
            "torch": torch.__version__}
    if not cfg.summarize_only:  # run_info describes sweeps
        (out_dir / "run_info.json").write_text(json.dumps(info, indent=1))
    print_table(summary, gains)
    print(f"{len(unique)} runs ({sweep_wall:.0f} s for the ones not already done); results in {out_dir}")
    return {"summary": summary, "gains": gains, "figures": figures, "info": info}


def spacetime(cfg: Config, path: Path) -> Path:
    trajectories = {}
    for method in ("base", "saint"):
        policy = make_policy(method, find_checkpoint(cfg, "saint", "onramp") if method == "saint" else None)
        rate = 0.0 if method == "base" else cfg.spacetime_penetration_rate
        env = SumoHighwayEnv("onramp", penetration_rate=rate, seed=cfg.spacetime_seed, merge_inflow=cfg.merge_inflow,
                             episode_length=cfg.episode_length)
        try:
            trajectories[method] = record_trajectories(env, policy)
        finally:
            env.close()
    return plot_spacetime(trajectories, path)


def print_table(summary: list[dict], gains: list[dict]) -> None:
    by_key = {(r["experiment"], r["x"], r["method"], r["metric"]): r for r in summary}
    print(f"{'experiment':16} {'x':>7} {'method':9} {'near-coll. events':>22} {'mean speed m/s':>20} "
          f"{'|accel| m/s2':>18}")
    for experiment, x, method, metric in by_key:
        if metric != "near_collision_events":
            continue
        cells = []
        for m in ("near_collision_events", "mean_speed", "mean_abs_accel"):
            s = by_key[(experiment, x, method, m)]
            cells.append(f"{s['estimate']:.4g} [{s['ci_low']:.3g}, {s['ci_high']:.3g}]")
        print(f"{experiment:16} {x:7g} {method:9} {cells[0]:>22} {cells[1]:>20} {cells[2]:>18}")
    for g in gains:
        if g["metric"] in ("near_collision_events", "mean_speed") and g["versus"] in ("zhu", "base"):
            print(f"gain SAINT vs {g['versus']:5} {g['experiment']:16} x={g['x']:<6g} {g['metric']:22} "
                  f"{g['gain_pct']:+7.1f} % [{g['gain_pct_ci_low']:+.1f}, {g['gain_pct_ci_high']:+.1f}]")


if __name__ == "__main__":
    main(parse_config())
