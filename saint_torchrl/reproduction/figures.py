"""The paper's figures, regenerated from sweep summaries, one PNG each, with 95 % CI bars.

:data:`PAPER_FIGURES` maps each file name to the experiment, the metric and the paper
figure it stands for; :func:`write_figures` writes every one whose experiment has
results. Safety is the near-collision event count (a vehicle entering a
near-collision situation), efficiency the mean speed, comfort the mean ``|acceleration|``.

Figures are drawn on :class:`matplotlib.figure.Figure` objects, never through
``pyplot``: importing this module selects no backend and opens no window, so it is
safe in notebooks and on servers alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from saint_torchrl.reproduction.sweep_plan import METHOD_LABELS

__all__ = [
    "PAPER_FIGURES",
    "METHOD_STYLE",
    "METRIC_LABELS",
    "method_style",
    "plot_metric",
    "plot_latency_cdf",
    "plot_spacetime",
    "write_figures",
]


METHOD_COLOURS = {
    "base": "0.55",
    "zhu": "tab:orange",
    "saint": "tab:blue",
    "ablation": "tab:green",
    "ablation_trained": "tab:olive",
    "fixed": "tab:purple",
    "random": "tab:red",
    "ppo": "tab:brown",
    "saint_drac": "darkcyan",
}
METHOD_STYLE = {method: (METHOD_LABELS[method], colour) for method, colour in METHOD_COLOURS.items()}  # label, colour
# one's own agents (SweepPlan.agent): labelled by their names, coloured in turn
OWN_AGENT_COLOURS = ("tab:pink", "tab:cyan", "black", "tab:gray", "gold", "navy")


def method_style(method: str, methods: Sequence[str] = ()) -> tuple[str, str]:
    """(label, colour) of a method; an agent of one's own: its name, and a colour by its place among ``methods``.

    Examples:
        >>> method_style("saint"), method_style("mine", ["base", "mine"])
        (('SAINT-ACC', 'tab:blue'), ('mine', 'tab:pink'))
    """
    if method in METHOD_STYLE:
        return METHOD_STYLE[method]
    own = [m for m in dict.fromkeys(methods) if m not in METHOD_STYLE]
    place = own.index(method) if method in own else 0
    return method, OWN_AGENT_COLOURS[place % len(OWN_AGENT_COLOURS)]


METRIC_LABELS = {
    "near_collisions": "near collisions (vehicle-sub-steps / run)",
    "near_collision_events": "near collisions (events / run)",
    "collisions": "collisions / run",
    "mean_speed": "mean speed (m/s)",
    "mean_abs_accel": "mean |acceleration| (m/s$^2$)",
    "mean_abs_jerk": "mean |jerk| (m/s$^3$)",
    "throughput": "throughput (veh/h)",
    "decision_ms": "decision latency (ms)",
}
X_LABELS = {
    "penetration_on": "penetration rate (%)",
    "penetration_off": "penetration rate (%)",
    "merging": "merging inflow (veh/h)",
    "exiting": "exiting inflow (veh/h)",
    "interval": "update interval (s)",
    "motivation": "TTC* (s)",
    "algorithms": "penetration rate (%)",
    "roundabout_entry_flow": "entry flow (veh/h per arm)",
}
SAFETY, EFFICIENCY, COMFORT = "near_collision_events", "mean_speed", "mean_abs_accel"
# file stem -> (experiment, metric, the paper's figure, methods or None for all)
PAPER_FIGURES = {
    "fig_motivation_safety": ("motivation", SAFETY, "Fig. 1: effect of TTC* on driving safety", None),
    "fig_motivation_speed": ("motivation", EFFICIENCY, "Fig. 2: effect of TTC* on traffic efficiency", None),
    "fig_penetration_on_safety": (
        "penetration_on",
        SAFETY,
        "on-ramp: driving safety vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_penetration_on_efficiency": (
        "penetration_on",
        EFFICIENCY,
        "on-ramp: traffic efficiency vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_penetration_on_comfort": (
        "penetration_on",
        COMFORT,
        "on-ramp: driving comfort vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_penetration_off_safety": (
        "penetration_off",
        SAFETY,
        "off-ramp: driving safety vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_penetration_off_efficiency": (
        "penetration_off",
        EFFICIENCY,
        "off-ramp: traffic efficiency vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_penetration_off_comfort": (
        "penetration_off",
        COMFORT,
        "off-ramp: driving comfort vs penetration",
        ("base", "zhu", "saint"),
    ),
    "fig_merging_safety": ("merging", SAFETY, "effect of merging traffic on driving safety", None),
    "fig_merging_efficiency": ("merging", EFFICIENCY, "effect of merging traffic on traffic efficiency", None),
    "fig_merging_comfort": ("merging", COMFORT, "effect of merging traffic on driving comfort", None),
    "fig_exiting_safety": ("exiting", SAFETY, "effect of exiting traffic on driving safety", None),
    "fig_exiting_efficiency": ("exiting", EFFICIENCY, "effect of exiting traffic on traffic efficiency", None),
    "fig_exiting_comfort": ("exiting", COMFORT, "effect of exiting traffic on driving comfort", None),
    "fig_interval_efficiency": ("interval", EFFICIENCY, "effect of the update interval", None),
    "fig_ablation_on_safety": (
        "penetration_on",
        SAFETY,
        "ablation (on-ramp): TTC agent vs constant TTC*",
        ("zhu", "ablation", "ablation_trained", "saint"),
    ),
    "fig_ablation_on_efficiency": (
        "penetration_on",
        EFFICIENCY,
        "ablation (on-ramp): traffic efficiency",
        ("zhu", "ablation", "ablation_trained", "saint"),
    ),
    "fig_ablation_off_safety": (
        "penetration_off",
        SAFETY,
        "ablation (off-ramp): TTC agent vs constant TTC*",
        ("zhu", "ablation", "ablation_trained", "saint"),
    ),
    "fig_ablation_off_efficiency": (
        "penetration_off",
        EFFICIENCY,
        "ablation (off-ramp): traffic efficiency",
        ("zhu", "ablation", "ablation_trained", "saint"),
    ),
    "fig_algorithms_safety": ("algorithms", SAFETY, "SAINT-ACC trained with DQN vs PPO: driving safety", None),
    "fig_algorithms_efficiency": ("algorithms", EFFICIENCY, "SAINT-ACC trained with DQN vs PPO: efficiency", None),
    # section 4.1's roundabout figure: mean speed of SAINT-ACC and the baselines (and safety beside it)
    "fig_roundabout_efficiency": (
        "roundabout_entry_flow",
        EFFICIENCY,
        "roundabout figure (section 4.1): traffic efficiency vs entry flow",
        None,
    ),
    "fig_roundabout_safety": ("roundabout_entry_flow", SAFETY, "roundabout: driving safety vs entry flow", None),
}
CATEGORICAL = {
    "penetration_on",
    "penetration_off",
    "merging",
    "exiting",
    "algorithms",
    "roundabout_entry_flow",
}  # grouped bars
PERCENT_X = {"penetration_on", "penetration_off", "algorithms"}  # x is a share, drawn in %


def _x_tick(experiment: str, x: float) -> str:
    return f"{x * 100:g}" if experiment in PERCENT_X else f"{x:g}"


def plot_metric(
    summary: Sequence[dict],
    experiment: str,
    metric: str,
    path: str | Path,
    *,
    title: str = "",
    methods: Sequence[str] | None = None,
) -> Path:
    """One metric of one experiment: grouped bars (grids) or lines (continuous x), CI bars.

    ``methods`` picks among the harness's methods; agents of one's own (methods it does not
    know, ``SweepPlan.agent``) are drawn beside them, after them.
    """
    rows = [
        r
        for r in summary
        if r["experiment"] == experiment
        and r["metric"] == metric
        and (methods is None or r["method"] in methods or r["method"] not in METHOD_STYLE)
    ]
    if not rows:
        raise ValueError(f"no summary rows for experiment {experiment!r} and metric {metric!r}")
    own = [m for m in dict.fromkeys(r["method"] for r in rows) if m not in METHOD_STYLE]
    present = [m for m in (methods or METHOD_STYLE) if any(r["method"] == m for r in rows)] + own
    xs = sorted({r["x"] for r in rows})
    figure = Figure(figsize=(5.0, 3.4), dpi=110)
    axis = figure.subplots()
    width = 0.8 / len(present)
    for i, method in enumerate(present):
        by_x = {r["x"]: r for r in rows if r["method"] == method}
        points = [x for x in xs if x in by_x]
        estimate = np.array([by_x[x]["estimate"] for x in points])
        error = np.array(
            [
                [by_x[x]["estimate"] - by_x[x]["ci_low"] for x in points],
                [by_x[x]["ci_high"] - by_x[x]["estimate"] for x in points],
            ]
        )
        label, colour = method_style(method, present)
        if experiment in CATEGORICAL:
            where = np.array([xs.index(x) for x in points]) + (i - (len(present) - 1) / 2) * width
            axis.bar(where, estimate, width, yerr=error, capsize=2, label=label, color=colour)
        else:
            axis.errorbar(points, estimate, yerr=error, capsize=3, marker="o", label=label, color=colour)
    if experiment in CATEGORICAL:
        axis.set_xticks(range(len(xs)), [_x_tick(experiment, x) for x in xs])
    axis.set_xlabel(X_LABELS.get(experiment, "x"))
    axis.set_ylabel(METRIC_LABELS.get(metric, metric))
    n = min(r["n"] for r in rows)
    axis.set_title(
        f"{title}\n(mean, 95 % bootstrap CI, {n} runs / point)" if title else f"{n} runs / point", fontsize=8
    )
    axis.legend(fontsize=7)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path)
    return path


def plot_latency_cdf(latencies: dict[str, Sequence[float]], path: str | Path) -> Path:
    """CDF of per-decision latency (ms) per method (the paper's computational-delay figure)."""
    figure = Figure(figsize=(5.0, 3.4), dpi=110)
    axis = figure.subplots()
    for method, values in latencies.items():
        values = np.sort(np.asarray(values, dtype=float))
        label, colour = method_style(method, list(latencies))
        axis.step(
            values,
            np.arange(1, len(values) + 1) / len(values),
            where="post",
            color=colour,
            label=f"{label} (mean {values.mean():.3f} ms, {len(values)} decisions)",
        )
    axis.set_xscale("log")
    axis.xaxis.set_minor_formatter(NullFormatter())  # labelled minor ticks overlap on a log axis
    axis.set_xlabel("decision latency (ms)")
    axis.set_ylabel("CDF")
    axis.set_title("computational delay of one greedy decision", fontsize=8)
    axis.legend(fontsize=7)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path)
    return Path(path)


def plot_spacetime(
    trajectories: dict[str, dict], path: str | Path, *, lane: int = 0, speed_limit: float = 33.33
) -> Path:
    """Space-time diagrams side by side, one panel per method, coloured by speed.

    Args:
        trajectories: method -> :func:`~saint_torchrl.reproduction.trajectories.record_trajectories` output.
        lane: mainline lane to draw (0: the right-most, beside the ramp).
    """
    figure = Figure(figsize=(5.0 * len(trajectories), 3.8), dpi=110)
    axes = figure.subplots(1, len(trajectories), sharey=True, squeeze=False)
    image = None
    for axis, (method, traj) in zip(axes[0], trajectories.items()):
        keep = traj["lane"] == lane
        image = axis.scatter(
            traj["time"][keep],
            traj["position"][keep],
            c=traj["speed"][keep],
            s=0.6,
            cmap="RdYlGn",
            vmin=0.0,
            vmax=speed_limit,
            rasterized=True,
        )
        axis.set_title(METHOD_STYLE[method][0], fontsize=9)
        axis.set_xlabel("time (s)")
    axes[0][0].set_ylabel(f"position on the mainline (m), lane {lane}")
    figure.colorbar(image, ax=axes[0].tolist(), label="speed (m/s)")
    figure.savefig(path)
    return Path(path)


def write_figures(summary: Sequence[dict], out_dir: str | Path) -> list[Path]:
    """Every :data:`PAPER_FIGURES` entry whose experiment is in ``summary``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    have = {(r["experiment"], r["method"]) for r in summary}
    written = []
    for stem, (experiment, metric, title, methods) in PAPER_FIGURES.items():
        if not any(e == experiment and (methods is None or m in methods) for e, m in have):
            continue
        if methods is not None and stem.startswith("fig_ablation") and (experiment, "ablation") not in have:
            continue
        written.append(plot_metric(summary, experiment, metric, out_dir / f"{stem}.png", title=title, methods=methods))
    return written
