"""Reproduce the paper's experiments: sweep, statistics, figures.

    python recipes/evaluate.py                                   # every experiment, 10 runs / point
    python recipes/evaluate.py --experiments penetration_on --runs 200
    python recipes/evaluate.py --experiments merging exiting --workers 2 --out-dir results/density

Every setting is a field of ``saint_torchrl.reproduction.SweepPlan`` and a flag of the
same name (``--help`` lists them with their units).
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

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.reproduction.settings import SweepPlan  # torch-free: --help loads no torch


def print_table(summary: list[dict], gains: list[dict]) -> None:
    by_key = {(r["experiment"], r["x"], r["method"], r["metric"]): r for r in summary}
    print(
        f"{'experiment':16} {'x':>7} {'method':9} {'near-coll. events':>22} {'mean speed m/s':>20} {'|accel| m/s2':>18}"
    )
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
            print(
                f"gain SAINT vs {g['versus']:5} {g['experiment']:16} x={g['x']:<6g} {g['metric']:22} "
                f"{g['gain_pct']:+7.1f} % [{g['gain_pct_ci_low']:+.1f}, {g['gain_pct_ci_high']:+.1f}]"
            )


if __name__ == "__main__":
    plan = tyro.cli(SweepPlan, description=__doc__)
    from saint_torchrl.reproduction.pipeline import run_plan  # torch, TorchRL, matplotlib: only for a sweep

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    result = run_plan(plan, progress=tqdm)
    print_table(result["summary"], result["gains"])
