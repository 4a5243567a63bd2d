"""Reproduce the paper's experiments: sweep, statistics, figures.

    python recipes/evaluate.py                                   # every experiment, 10 runs / point
    python recipes/evaluate.py --experiments penetration_on --runs 200
    python recipes/evaluate.py --experiments merging exiting --workers 2 --out-dir results/density
    python recipes/evaluate.py --agent mine=runs/saint-onramp-s0 --runs 20 --out-dir results/mine   # your agent

Every setting is a field of ``saint_torchrl.reproduction.SweepPlan`` and a flag of the
same name (``--help`` lists them with their units).
Methods are evaluated greedily from the checkpoints in ``checkpoint_dir`` (default: the
current report's agents, ``docs/results/iso-time-gap-segment-delay``, on-ramp ones so far;
``docs/results/paper-regime-event`` has the previous report's, every scenario):
``<agent>-<scenario>-s<checkpoint_seed>-policy.pt``, or the run folder
``<agent>-<scenario>-s<checkpoint_seed>/`` that ``recipes/saint_acc.py`` writes.
Run ``i`` of every method and point uses traffic seed ``first_seed + i``.

``--agent NAME=PATH`` (several allowed) evaluates your own trained agents (a ``policy.pt``,
``checkpoint.pt`` or run folder of any method, DQN or PPO), each a method named NAME, on
the same seeds as Base, Zhu and SAINT-ACC, in the experiments that evaluate SAINT-ACC on
the scenario it was trained on (or in those named by ``--experiments``), with its paired
gains over every other method (docs/evaluate_your_agent.md).
A method given in ``--methods`` that a named experiment lacks is an error; under
``--experiments all`` the experiments with none of them are left out.

``out_dir`` receives ``results.jsonl`` (one line per finished run, appended as runs
end: rerunning the same command skips them), ``summary.csv`` (mean and 95 % bootstrap
CI per point, method and metric), ``gains.csv`` (paired gains of SAINT-ACC over every
other method), ``figures/*.png`` (one per paper figure) and ``run_info.json``.
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.sweep_plan import EVALUATION_METHODS, SweepPlan  # torch-free: --help loads no torch

# the table's columns: metric, heading (the measure and its unit), decimals (one fixed-point notation per column)
COLUMNS = (
    ("near_collision_events", "near-coll. events", 0),
    ("mean_speed", "mean speed m/s", 2),
    ("mean_abs_accel", "|accel| m/s2", 3),
)
GAIN_METRICS = ("near_collision_events", "mean_speed")


def print_table(summary: list[dict], gains: list[dict], caveats: dict | None = None) -> None:
    """Per point and method the mean [95 % CI] of each column, then the paired gains in %.

    A cell from fewer than 5 runs gives the run count in place of a CI; a method whose agents
    took no or few gradient steps (``caveats``: warned of once, before the sweep) is marked.
    """
    from saint_torchrl.reproduction.bootstrap import estimate_cell, gain_cell  # torch: the sweep has loaded it

    caveats = caveats or {}
    by_key = {(r["experiment"], r["x"], r["method"], r["metric"]): r for r in summary}
    names = {r["method"]: r["method"] + (" (!)" if r["method"] in caveats else "") for r in summary}
    width = max([9, *(len(name) for name in names.values())])  # your agents are named by you
    print("per episode: mean [95 % bootstrap CI] over the runs (fewer than 5 runs: their count, no CI)")
    print(f"{'experiment':16} {'x':>7} {'method':{width}}" + "".join(f" {title:>24}" for _, title, _ in COLUMNS))
    for experiment, x, method, metric in by_key:
        if metric != COLUMNS[0][0]:
            continue
        cells = []
        for key, _, digits in COLUMNS:
            s = by_key[(experiment, x, method, key)]
            cells.append(estimate_cell(s["estimate"], s["ci_low"], s["ci_high"], s["n"], digits))
        print(f"{experiment:16} {x:7g} {names[method]:{width}}" + "".join(f" {cell:>24}" for cell in cells))
    for g in gains:
        own = g["method"] not in EVALUATION_METHODS  # your agent: its gains over Base, Zhu and SAINT-ACC
        if g["metric"] in GAIN_METRICS and g["versus"] in (("zhu", "base", "saint") if own else ("zhu", "base")):
            name = g["method"] if own else "SAINT"
            cell = gain_cell(g["gain_pct"], g["gain_pct_ci_low"], g["gain_pct_ci_high"], g["n"])
            print(f"gain {name} vs {g['versus']:5} {g['experiment']:16} x={g['x']:<6g} {g['metric']:22} {cell}")
    if caveats:
        print("(!): its agents took no or few gradient steps (the warning above the sweep says how many)")


if __name__ == "__main__":
    with recipe(logging.INFO):
        plan = tyro.cli(SweepPlan, description=__doc__)
        from saint_torchrl.reproduction.pipeline import run_plan  # torch, TorchRL, matplotlib: only for a sweep

        result = run_plan(plan, progress=tqdm)
        print_table(result["summary"], result["gains"], result["caveats"])
