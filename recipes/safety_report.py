"""Safety at speed from a finished sweep: the surrogate measures per method, SAINT-ACC against Zhu, one figure.

    python recipes/safety_report.py                   # docs/reproduction-at-speed -> docs/guide/safety.md
    python recipes/safety_report.py --experiments penetration_off --block-prefix offramp

Reads the sweep's runs (no simulation; the sweep must have the surrogate measures, i.e. be
run since they exist: ``recipes/evaluate.py`` writes them in every row). For each experiment
it fills three blocks of the Markdown page: ``<!-- PREFIX-shares:begin -->`` (what each
measure sees: its share at speed), ``<!-- PREFIX-measures:begin -->`` (each measure's mean
per run and 95 % CI per method and point) and ``<!-- PREFIX-versus:begin -->`` (the paired
gain of ``--method`` over ``--versus`` on every measure and point: positive = safer),
writes the figure of the measures' distributions and prints where, if anywhere, the method
is safer.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.markdown_blocks import write_block  # torch-free


@dataclasses.dataclass
class Config:
    results: str = "docs/reproduction-at-speed"  # a finished sweep's out_dir (results.jsonl, run_info.json)
    markdown: str = "docs/guide/safety.md"  # the page whose blocks are filled
    runs: int | None = None  # runs per point (default: the sweep's, from run_info.json)
    experiments: tuple[str, ...] = ("penetration_on",)  # the sweep's experiments to report, one pair of blocks each
    block_prefix: tuple[str, ...] = ("onramp",)  # per experiment, its blocks' prefix (PREFIX-measures, PREFIX-versus)
    methods: tuple[str, ...] = ("base", "zhu", "saint", "ablation_trained")  # the methods of the measures table
    method: str = "saint"  # the method compared ...
    versus: str = "zhu"  # ... against this one, paired by traffic seed
    figure_points: tuple[float, ...] = (0.05, 0.2, 0.8)  # the points (x) the figure shows
    figure: str = "docs/guide/safety_at_speed.png"  # the figure of the first experiment (others: _<prefix>.png)


def main(cfg: Config) -> None:
    if len(cfg.block_prefix) != len(cfg.experiments):
        raise ValueError(
            f"block_prefix must name one prefix per experiment ({len(cfg.experiments)}), got {len(cfg.block_prefix)}"
        )
    from saint_torchrl.reproduction import safety_at_speed  # torch and matplotlib: not for --help
    from saint_torchrl.reproduction.claims_report import claim_points, sweep_plan

    results = Path(cfg.results)
    points, _ = claim_points(sweep_plan(results, cfg.runs), results)
    for i, (experiment, prefix) in enumerate(zip(cfg.experiments, cfg.block_prefix)):
        if experiment not in points or not points[experiment]:
            raise ValueError(f"experiments: {experiment!r} has no runs in {results} (it has {sorted(points)})")
        found = points[experiment]
        methods = [m for m in cfg.methods if any(method == m for _, method in found)]
        measures = safety_at_speed.measures_table(found, methods)
        comparisons = safety_at_speed.comparison(found, cfg.method, cfg.versus)
        versus = safety_at_speed.comparison_table(comparisons)
        write_block(cfg.markdown, f"{prefix}-measures", measures)
        write_block(cfg.markdown, f"{prefix}-versus", versus)
        xs_found = sorted({x for x, _ in found})
        cells = [(xs_found[0], "base")] + [(x, m) for x in cfg.figure_points for m in (cfg.versus, cfg.method)]
        shares = safety_at_speed.speed_shares(found, [c for c in cells if c in found])
        write_block(cfg.markdown, f"{prefix}-shares", shares)
        figure = Path(cfg.figure) if i == 0 else Path(cfg.figure).with_name(f"{Path(cfg.figure).stem}_{prefix}.png")
        xs = [x for x in cfg.figure_points if any(px == x for px, _ in found)]
        safety_at_speed.plot_distributions(found, methods, xs, figure)
        print(f"## {experiment}\n\n{measures}\n\n{cfg.method} against {cfg.versus}:\n\n{versus}\n")
        safer = safety_at_speed.safer_somewhere(comparisons)
        where = ", ".join(f"{c.metric} at {c.x:g}" for c in safer) or "nowhere"
        print(f"{cfg.method} safer than {cfg.versus} (95 % CI excluding 0): {where}; figure: {figure}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
