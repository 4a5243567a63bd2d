"""Safety at speed: the surrogate measures per method and condition, SAINT-ACC against Zhu on each, one figure.

Reads a finished sweep's runs (no simulation), as :mod:`~saint_torchrl.reproduction.claims_report`
does, and answers the question of ``docs/guide/safety.md``: *is SAINT-ACC safer than Zhu at
speed, by any measure, at any penetration rate?* :func:`measures_table` gives each measure's
mean per run with its 95 % bootstrap CI per method and point; :func:`comparison_table` the
paired gain of one method over another on every measure and point (a relative gain, or the
absolute per-run difference where the reference's mean is 0, as the claims do) with its
direction verdict; :func:`plot_distributions` the measures' per-run distributions per method.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
from matplotlib.figure import Figure

from saint_torchrl.reproduction.bootstrap import RESAMPLES, agent_of, percentile_interval, resample_indices
from saint_torchrl.reproduction.claims import Claim, evaluate_claim, judge
from saint_torchrl.reproduction.figures import method_style
from saint_torchrl.reproduction.plan import Points
from saint_torchrl.reproduction.verdicts import VerdictClass

__all__ = [
    "SAFETY_MEASURES_AT_SPEED",
    "comparison",
    "comparison_table",
    "measures_table",
    "plot_distributions",
    "safer_somewhere",
    "speed_shares",
]

# the measures split by the vehicle's speed (evaluation.SURROGATE_METRICS and the near-collision events)
SPLIT_MEASURES = {
    "near_collision_events": "near collisions (the paper's count)",
    "tet": "TET (TTC <= 1.5 s)",
    "tit": "TIT",
    "drac_events": "DRAC > 3 m/s²",
    "mdrac_events": "MDRAC > 3.4 m/s²",
    "hard_braking_events": "hard braking > 3 m/s²",
    "pet_conflicts": "PET < 2 s",
}

# metric -> (label, unit): the surrogate measures at speed first, then the paper's count and TIT in all
SAFETY_MEASURES_AT_SPEED = {
    "tit_at_speed": ("TIT at speed", "s²"),
    "tet_at_speed": ("TET at speed", "s"),
    "drac_events_at_speed": ("DRAC > 3 m/s² at speed", "events"),
    "mdrac_events_at_speed": ("MDRAC > 3.4 m/s² at speed", "events"),
    "hard_braking_events_at_speed": ("hard braking > 3 m/s² at speed", "events"),
    "pet_conflicts": ("PET < 2 s at merges/diverges", "events"),
    "near_collision_events_at_speed": ("near collisions at speed", "events"),
    "tit": ("TIT, all speeds", "s²"),
    "near_collision_events": ("near collisions (the paper's count)", "events"),
}


def speed_shares(
    points: Points, cells: Sequence[tuple[float, str]], measures: Sequence[str] = tuple(SPLIT_MEASURES)
) -> str:
    """Markdown: what each measure sees: the share of its total (over all runs of a point) at speed (>= 5 m/s).

    Args:
        cells: the (x, method) points of the columns.
    """
    head = "| measure | " + " | ".join(f"{method_style(m)[0]} at {x:g}" for x, m in cells) + " |"
    lines = [head, "|---|" + "---|" * len(cells)]
    for metric in _measures_in(points, [m for m in measures if m in SPLIT_MEASURES]):
        shares = []
        for cell in cells:
            rows = points.get(cell, [])
            total = sum(row[metric] for row in rows)
            fast = sum(row[f"{metric}_at_speed"] for row in rows)
            shares.append(f"{100 * fast / total:.1f} % of {total / len(rows):.4g}" if total else "— (none)")
        lines.append(f"| {SPLIT_MEASURES[metric]} | " + " | ".join(shares) + " |")
    return "\n".join(lines)


def _measures_in(points: Points, measures: Sequence[str]) -> list[str]:
    rows = [row for point in points.values() for row in point]
    return [m for m in measures if rows and all(m in row for row in rows)]


def measures_table(
    points: Points,
    methods: Sequence[str],
    measures: Sequence[str] = tuple(SAFETY_MEASURES_AT_SPEED),
    labels: Mapping[str, tuple[str, str]] = SAFETY_MEASURES_AT_SPEED,
) -> str:
    """Markdown: per measure, point and method, the mean per run and its 95 % two-level bootstrap CI.

    Measures missing from some run (rows from before they existed) are left out. ``labels``:
    metric -> (label, unit) of the first column.
    """
    xs = sorted({x for x, _ in points})
    measures = _measures_in(points, measures)
    head = "| measure (unit) | x | " + " | ".join(method_style(m, methods)[0] for m in methods) + " |"
    lines = [head, "|---|---|" + "---|" * len(methods)]
    generator = torch.Generator().manual_seed(0)
    for metric in measures:
        label, unit = labels.get(metric, (metric, ""))
        for x in xs:
            cells = []
            for method in methods:
                rows = points.get((x, method), [])
                if not rows:
                    cells.append("—")
                    continue
                values = torch.tensor([row[metric] for row in rows], dtype=torch.float64)
                idx = resample_indices([agent_of(row, row) for row in rows], RESAMPLES, generator)
                low, high = percentile_interval(values[idx].mean(-1))
                cells.append(f"{float(values.mean()):.2f} [{low:.2f}, {high:.2f}]")
            lines.append(f"| {label} ({unit}) | {x:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class Comparison:
    """One method against another on one measure at one point: the result of ``evaluate_claim`` and its verdict."""

    metric: str
    x: float
    result: dict
    verdict: VerdictClass

    @property
    def safer(self) -> bool:
        """The candidate is safer: the CI excludes 0 on its side."""
        return self.verdict in (VerdictClass.REPRODUCED, VerdictClass.PARTLY)

    @property
    def less_safe(self) -> bool:
        return self.verdict is VerdictClass.CONTRADICTED


def comparison(
    points: Points, method: str, versus: str, measures: Sequence[str] = tuple(SAFETY_MEASURES_AT_SPEED)
) -> list[Comparison]:
    """``method`` against ``versus`` on every measure and point, paired by traffic seed (lower is safer)."""
    out = []
    for metric in _measures_in(points, measures):
        for x in sorted({x for x, m in points if m == method}):
            claim = Claim(f"{method} safer than {versus}", "", metric, "at", None, versus, x=x, method=method)
            result = evaluate_claim(claim, points)
            if result.get("ours") is None:
                continue
            out.append(Comparison(metric, x, result, judge(claim, result).kind))
    return out


def _cell(found: Comparison) -> str:
    r = found.result
    mark = " **safer**" if found.safer else " **less safe**" if found.less_safe else ""
    if r["unit"] == "%":
        return f"{r['ours']:+.1f} % [{r['low']:+.1f}, {r['high']:+.1f}]{mark}"
    return f"{r['ours']:+.2f} [{r['low']:+.2f}, {r['high']:+.2f}] per run{mark}"


def comparison_table(comparisons: Sequence[Comparison]) -> str:
    """Markdown: a row per measure, a column per point; each cell the gain (positive = safer) and its 95 % CI."""
    xs = sorted({c.x for c in comparisons})
    lines = ["| measure | " + " | ".join(f"{x:g}" for x in xs) + " |", "|---|" + "---|" * len(xs)]
    for metric in dict.fromkeys(c.metric for c in comparisons):
        by_x = {c.x: c for c in comparisons if c.metric == metric}
        cells = [_cell(by_x[x]) if x in by_x else "—" for x in xs]
        lines.append(f"| {SAFETY_MEASURES_AT_SPEED.get(metric, (metric,))[0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def safer_somewhere(comparisons: Sequence[Comparison]) -> list[Comparison]:
    """The measures and points where the candidate is safer, its CI excluding 0 (none: not safer anywhere)."""
    return [c for c in comparisons if c.safer]


def plot_distributions(
    points: Points,
    methods: Sequence[str],
    xs: Sequence[float],
    path: str | Path,
    measures: Sequence[str] = ("tit_at_speed", "drac_events_at_speed", "hard_braking_events_at_speed", "pet_conflicts"),
    xlabel: str = "penetration rate",
) -> Path:
    """Box plots of each measure's per-run values, a panel per measure, a box per method and point."""
    measures = _measures_in(points, measures)
    figure = Figure(figsize=(4.2 * len(measures), 4.0), layout="constrained")
    axes = figure.subplots(1, len(measures), squeeze=False)[0]
    width = 0.8 / len(methods)
    for ax, metric in zip(axes, measures):
        label, unit = SAFETY_MEASURES_AT_SPEED.get(metric, (metric, ""))
        for j, method in enumerate(methods):
            name, colour = method_style(method, methods)
            data = [[row[metric] for row in points.get((x, method), [])] for x in xs]
            where = [i + (j - (len(methods) - 1) / 2) * width for i in range(len(xs))]
            kept = [(w, d) for w, d in zip(where, data) if d]
            if not kept:
                continue
            boxes = ax.boxplot(
                [d for _, d in kept],
                positions=[w for w, _ in kept],
                widths=width * 0.9,
                patch_artist=True,
                showfliers=False,
                manage_ticks=False,
            )
            for patch in boxes["boxes"]:
                patch.set_facecolor(colour)
                patch.set_alpha(0.6)
            ax.plot([], [], color=colour, linewidth=6, alpha=0.6, label=name)
        ax.set_xticks(np.arange(len(xs)), [f"{x:g}" for x in xs])
        ax.set_xlabel(xlabel)
        ax.set_title(label, fontsize=10)
        ax.set_ylabel(f"per 7-min run ({unit})")
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path
