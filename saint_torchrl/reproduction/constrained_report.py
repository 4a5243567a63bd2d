"""The constrained-RL experiment's tables and figure: speed, safety at speed and episode cost per agent.

Reads a finished sweep's runs (no simulation), as :mod:`~saint_torchrl.reproduction.safety_at_speed`
does, and answers the two questions of ``docs/guide/constrained.md#experiment``: *does a
constraint on the episode cost buy safety at speed more cheaply in speed than SAINT-ACC's reward
shaping, and does a DRAC threshold agent do better than the TTC one?*

- :func:`measures_table`: each measure's mean per run and its 95 % two-level bootstrap CI per
  method and point (speed, episode cost, the paper's count, the measures at speed).
- :func:`limit_table`: how often each method keeps within each cost limit, per run and per agent.
- :func:`versus_table`: each method against a reference (SAINT-ACC), paired by traffic seed, on
  speed, cost and the measures at speed: positive = better (faster, cheaper, safer).
- :func:`plot_speed_cost`: mean speed against episode cost, a point per trained agent.
- :func:`study_points`: runs an :class:`~saint_torchrl.reproduction.sweep_plan.AgentsStudy`'s
  sweep (resuming it) and returns its points, for these tables (``studies/constrained.py``,
  ``studies/multi_agent.py``).

Examples:
    >>> rows = [{"episode_cost": 10.0, "checkpoint_sha": "s0"}, {"episode_cost": 30.0, "checkpoint_sha": "s1"}]
    >>> points = {(0.2, "a"): rows}
    >>> print(limit_table(points, ["a"], (20.0,)))
    | method | x | runs with cost <= 20 | agents with mean cost <= 20 |
    |---|---|---|---|
    | a | 0.2 | 1 of 2 | 1 of 2 |
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from saint_torchrl.method.runs import ProgressFactory
from saint_torchrl.reproduction import safety_at_speed
from saint_torchrl.reproduction.bootstrap import MIN_RUNS_FOR_CI, agent_of, gain_cell
from saint_torchrl.reproduction.claims import ABSOLUTE, Claim, evaluate_claim
from saint_torchrl.reproduction.figures import method_style
from saint_torchrl.reproduction.pipeline import run_plan
from saint_torchrl.reproduction.plan import Points, build_specs, points_of
from saint_torchrl.reproduction.results_file import load_results
from saint_torchrl.reproduction.sweep_plan import AgentsStudy

__all__ = [
    "MARKERS",
    "MEASURES",
    "agent_means",
    "limit_table",
    "measures_table",
    "plot_speed_cost",
    "study_points",
    "versus_table",
]

# metric -> (label, unit): speed and cost first, then the paper's count and the measures at speed
MEASURES = {
    "mean_speed": ("mean speed", "m/s"),
    "episode_cost": ("episode cost (TTC < 1.5 s vehicle-sub-steps + 10 per collision)", "per run"),
    "near_collision_events": ("near collisions (the paper's count)", "events"),
    "near_collision_events_at_speed": ("near collisions at speed", "events"),
    "tit_at_speed": ("TIT at speed", "s²"),
    "drac_events_at_speed": ("DRAC > 3 m/s² at speed", "events"),
    "hard_braking_events_at_speed": ("hard braking > 3 m/s² at speed", "events"),
}


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")  # a method's marker in the figure, by its place


def measures_table(points: Points, methods: Sequence[str], measures: Sequence[str] = tuple(MEASURES)) -> str:
    """Markdown: per measure, point and method, the mean per run and its 95 % two-level bootstrap CI."""
    return safety_at_speed.measures_table(points, methods, measures, labels=MEASURES)


def agent_means(rows: Sequence[dict], metric: str) -> dict[tuple, float]:
    """The mean of ``metric`` over the runs of each trained agent (:func:`.bootstrap.agent_of`)."""
    by_agent: dict[tuple, list[float]] = {}
    for row in rows:
        by_agent.setdefault(agent_of(row), []).append(float(row[metric]))
    return {agent: float(np.mean(values)) for agent, values in by_agent.items()}


def limit_table(points: Points, methods: Sequence[str], limits: Sequence[float]) -> str:
    """Markdown: per method and point, the runs and the agents (their mean over runs) within each cost limit."""
    head = ["method", "x"]
    for limit in limits:
        head += [f"runs with cost <= {limit:g}", f"agents with mean cost <= {limit:g}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method in methods:
        for x in sorted({x for x, m in points if m == method}):
            rows = points[(x, method)]
            means = agent_means(rows, "episode_cost").values()
            cells = [method_style(method, methods)[0], f"{x:g}"]
            for limit in limits:
                within = sum(row["episode_cost"] <= limit for row in rows)
                cells += [f"{within} of {len(rows)}", f"{sum(m <= limit for m in means)} of {len(means)}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def versus_table(
    points: Points, methods: Sequence[str], versus: str = "saint", measures: Sequence[str] = tuple(MEASURES)
) -> str:
    """Markdown: a row per method and measure, a column per point; the paired gain over ``versus``.

    A cell is the relative gain in % (positive: faster, cheaper or safer than ``versus``) with its
    95 % paired two-level bootstrap CI, or the per-run difference where ``versus``'s mean is 0.
    """
    xs = sorted({x for x, m in points if m == versus})
    lines = ["| method | measure | " + " | ".join(f"{x:g}" for x in xs) + " |", "|---|---|" + "---|" * len(xs)]
    for method in methods:
        if method == versus:
            continue
        for metric in measures:
            cells = []
            for x in xs:
                claim = Claim(f"{method} against {versus}", "", metric, "at", None, versus, x=x, method=method)
                result = evaluate_claim(claim, points)
                if result.get("ours") is None:
                    cells.append("—")
                elif result["unit"] == ABSOLUTE and result["n"] < MIN_RUNS_FOR_CI:
                    cells.append(f"{result['ours']:+.2f}{ABSOLUTE} (n={result['n']}, no CI)")
                elif result["unit"] == ABSOLUTE:
                    cells.append(f"{result['ours']:+.2f} [{result['low']:+.2f}, {result['high']:+.2f}]{ABSOLUTE}")
                else:
                    cells.append(gain_cell(result["ours"], result["low"], result["high"], result["n"]))
            name = method_style(method, methods)[0]
            lines.append(f"| {name} | {MEASURES.get(metric, (metric,))[0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_speed_cost(
    points: Points, methods: Sequence[str], xs: Sequence[float], path: str | Path, limits: Sequence[float] = ()
) -> Path:
    """Mean speed against mean episode cost: a panel per point, a small marker per trained agent, a large per method.

    Dashed lines mark the cost ``limits``. Base, with no agent, is one marker.
    """
    figure = Figure(figsize=(5.2 * len(xs), 4.4), layout="constrained")
    axes = figure.subplots(1, len(xs), squeeze=False)[0]
    for ax, x in zip(axes, xs):
        for place, method in enumerate(methods):
            rows = points.get((x, method), [])
            if not rows:
                continue
            name, colour = method_style(method, methods)
            marker = MARKERS[place % len(MARKERS)]  # agents of one's own may share a colour with a method
            costs, speeds = agent_means(rows, "episode_cost"), agent_means(rows, "mean_speed")
            if len(costs) > 1:
                ax.scatter(
                    list(costs.values()), [speeds[a] for a in costs], color=colour, marker=marker, s=18, alpha=0.6
                )
            mean_cost = float(np.mean([r["episode_cost"] for r in rows]))
            mean_speed = float(np.mean([r["mean_speed"] for r in rows]))
            ax.scatter(
                [mean_cost], [mean_speed], color=colour, marker=marker, s=90, edgecolor="black", label=name, zorder=3
            )
        for limit in limits:
            ax.axvline(limit, color="grey", linestyle="--", linewidth=0.8)
            ax.annotate(
                f"limit {limit:g}",
                (limit, 1.0),
                xycoords=("data", "axes fraction"),
                fontsize=7,
                rotation=90,
                va="top",
                ha="right",
                color="grey",
            )
        ax.set_title(f"penetration {x:g}", fontsize=10)
        ax.set_xlabel("episode cost (TTC < 1.5 s vehicle-sub-steps + 10 per collision)")
        ax.set_ylabel("mean speed (m/s)")
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    return path


def study_points(study: AgentsStudy, progress: ProgressFactory | None = None) -> tuple[Points, list[str]]:
    """Runs ``study``'s sweep (what is done already is kept) and returns its points and methods in order.

    Args:
        study: the study's settings.
        progress: makes the sweep's progress bar (e.g. ``tqdm``).
    """
    plan = study.plan()
    run_plan(plan, progress=progress)
    experiment, specs = build_specs(plan)["penetration_on"]
    return points_of(specs, load_results(f"{study.out_dir}/results.jsonl")), list(experiment.methods)
