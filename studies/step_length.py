"""Which SUMO step length? Traffic, safety counts and the best TTC* at 0.1, 0.2 and 0.5 s, with no learning.

The paper gives no SUMO step length; 0.1 s is ours. A coarser step makes every episode
cheaper, but it also changes the physics: SUMO rounds each driver's ``actionStepLength``
(reaction time) up to a whole number of steps, inserts vehicles only at steps, and
checks collisions only at steps. This study runs the same traffic (same route files and
SUMO seeds) at each step length for Base (no equipped vehicle) and for fixed-gap ACC
traffic on the on-ramp, over merging inflows and seeds, and reports per condition:

* the insertion backlog (SUMO's ``vehicles.waiting``: the most during the episode and
  at its end) and how many vehicles entered (``vehicles.inserted``);
* Base's regime under merging: the mean speed of the segment;
* near-collision *events* (onsets: a vehicle entering a near collision), comparable
  across step lengths where per-sub-step samples are not, and the time spent in near
  collision (vehicle-seconds);
* real collisions;
* the best TTC* of R_TTC under the default reading (``DEFAULT_TTC_READING``) with the
  paper's weights, scored offline at every TTC* of the grid on the same recording
  (``saint_torchrl.reproduction.studies.score_ttc_readings``);
* the wall time of an episode.

It writes ``step_length.csv`` (one row per episode) and ``step_length.png`` under
``--out-dir`` and prints the table ``docs/step_length.md`` quotes.

    python studies/step_length.py --workers 1                       # the committed figure
    python studies/step_length.py --seeds 1 --episode-length 120    # a quick look
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl import TrafficDemand
from saint_torchrl.cli import flags_named, recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.method.training_configs import DEFAULT_TTC_READING
from saint_torchrl.reproduction.studies import (  # torch-free until a function simulates or scores
    check_study,
    fixed_policy,
    near_collision_onsets,
    read_rows,
    record_episode,
    run_grid,
    score_ttc_readings,
    ttc_thresholds,
)

METRICS = (
    "backlog_max",
    "backlog_end",
    "inserted",
    "mean_speed",
    "near_events",
    "near_seconds",
    "collisions",
    "best_ttc",
    "wall_s",
)


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # catalogue scenario (on-ramp: merging inflows)
    step_lengths: tuple[float, ...] = (0.1, 0.2, 0.5)  # s, SUMO's step (each divides the decision interval)
    merge_inflows: tuple[float, ...] = (200.0, 1200.0, 2200.0)  # veh/h from the on-ramp
    penetration_rates: tuple[float, ...] = (0.2, 0.8)  # shares of fixed-gap ACC vehicles (Base adds 0)
    gap: float = 3.0  # m, the commanded gap of the ACC traffic
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    seeds: int = 3  # traffic seeds per condition (the same seeds at every step length)
    first_seed: int = 2000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    reading: str = DEFAULT_TTC_READING  # the R_TTC reading whose best TTC* is reported
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where step_length.csv and step_length.png go
    plot_only: bool = False  # redraw the table and figure from out_dir/step_length.csv (no SUMO)


@dataclasses.dataclass(frozen=True)
class Job:
    step_length: float
    penetration_rate: float
    merge_inflow: float
    seed: int

    @property
    def policy(self) -> str:
        return "Base" if self.penetration_rate == 0 else f"ACC {self.penetration_rate:.0%}"


def jobs(cfg: Config) -> list[Job]:
    rates = (0.0, *[p for p in cfg.penetration_rates if p > 0])
    return [
        Job(step, rate, merge, cfg.first_seed + s)
        for step, rate, merge, s in itertools.product(cfg.step_lengths, rates, cfg.merge_inflows, range(cfg.seeds))
    ]


def run(cfg: Config, job: Job) -> dict:
    """One episode at one step length: the row of ``step_length.csv``."""
    # torch and TorchRL load in the worker processes that simulate: --help needs neither
    import torch

    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.method.ttc_reward_readings import best_thresholds

    torch.set_num_threads(1)
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=job.penetration_rate,
        merge_inflow=job.merge_inflow,
        mainline_inflow=cfg.mainline_inflow,
        step_length=job.step_length,
        episode_length=cfg.episode_length,
        driver=cfg.driver,
        seed=job.seed,
    )
    speeds, backlog = [], [0]

    def measure(td) -> None:
        speeds.append(float(td["next", "traffic", "mean_speed"]))
        backlog[0] = max(backlog[0], env.simulation.statistic("vehicles.waiting"))

    start = time.perf_counter()
    try:
        recording = record_episode(env, fixed_policy(None if job.penetration_rate == 0 else cfg.gap), each=measure)
        backlog_end = env.simulation.statistic("vehicles.waiting")
        inserted = env.simulation.statistic("vehicles.inserted")
    finally:
        env.close()
    wall = time.perf_counter() - start
    scores = score_ttc_readings(recording, cfg.reading, ttc_thresholds(), decision_interval=1.0)
    near, valid = recording["near_collision"], recording["valid"]
    return {
        "step_length": job.step_length,
        "policy": job.policy,
        "penetration_rate": job.penetration_rate,
        "merge_inflow": job.merge_inflow,
        "seed": job.seed,
        "backlog_max": backlog[0],
        "backlog_end": backlog_end,
        "inserted": inserted,
        "mean_speed": float(np.mean(speeds)),
        "near_events": near_collision_onsets(recording),
        "near_seconds": float((near & valid).sum()) * job.step_length,
        "collisions": int(recording["collisions"].sum()),
        "best_ttc": best_thresholds(scores["reward"], ttc_thresholds().tolist())[0],
        "wall_s": wall,
    }


def table(rows: list[dict], cfg: Config) -> str:
    """Markdown: per condition and step length, the seed mean (and range) of each metric."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[row["policy"], row["merge_inflow"], row["step_length"]].append(row)
    header = "| traffic | merge veh/h | step s | " + " | ".join(METRICS) + " |"
    lines = [header, "|---|---|---|" + "---|" * len(METRICS)]
    for (policy, merge, step), members in groups.items():
        cells = []
        for metric in METRICS:
            values = np.array([m[metric] for m in members], dtype=float)
            digits = 2 if metric in ("mean_speed", "wall_s", "near_seconds", "best_ttc") else 0
            spread = f" ({values.min():.{digits}f}-{values.max():.{digits}f})" if len(values) > 1 else ""
            cells.append(f"{values.mean():.{digits}f}{spread}")
        lines.append(f"| {policy} | {merge:g} | {step:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], cfg: Config, path: Path) -> None:
    shown = ("backlog_max", "mean_speed", "near_events", "collisions", "best_ttc", "wall_s")
    titles = {
        "backlog_max": "insertion backlog (most waiting)",
        "mean_speed": "mean speed (m/s)",
        "near_events": "near-collision events per episode",
        "collisions": "real collisions per episode",
        "best_ttc": f"best TTC* (s), {cfg.reading} reading",
        "wall_s": "wall time per episode (s)",
    }
    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw

    fig = Figure(figsize=(15, 8.5))
    axes = fig.subplots(2, 3).ravel()
    policies = list(dict.fromkeys(row["policy"] for row in rows))
    styles = dict(zip(policies, ["-", "--", ":", "-."]))
    colours = dict(zip(cfg.step_lengths, ["tab:blue", "tab:orange", "tab:red", "tab:green"]))
    for ax, metric in zip(axes, shown):
        for policy, step in itertools.product(policies, cfg.step_lengths):
            members = [r for r in rows if r["policy"] == policy and r["step_length"] == step]
            inflows = sorted({r["merge_inflow"] for r in members})
            per = [[r[metric] for r in members if r["merge_inflow"] == m] for m in inflows]
            mean = [np.mean(v) for v in per]
            low, high = [np.min(v) for v in per], [np.max(v) for v in per]
            ax.errorbar(
                inflows,
                mean,
                yerr=[np.subtract(mean, low), np.subtract(high, mean)],
                linestyle=styles[policy],
                color=colours[step],
                marker="o",
                capsize=2,
                label=f"{policy}, {step:g} s",
            )
        ax.set(title=titles[metric], xlabel="merging inflow (veh/h)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(
        f"SUMO step length with no learning: {cfg.scenario}, {cfg.seeds} seeds, {cfg.episode_length:g} s episodes, "
        f"ACC gap {cfg.gap:g} m (mean, bars: range over seeds)"
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=110)


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "step_length.csv")
    else:
        from saint_torchrl import SumoHighwayEnv  # torch and TorchRL: not for --help

        with flags_named(step_length="step_lengths"):  # bad values fail now, named by this study's flag
            for step in cfg.step_lengths:
                SumoHighwayEnv(cfg.scenario, step_length=step, episode_length=cfg.episode_length).close()
        jobs_ = [(cfg, job) for job in jobs(cfg)]
        rows = run_grid(run, jobs_, workers=cfg.workers, path=out / "step_length.csv", progress=tqdm)
    plot(rows, cfg, out / "step_length.png")
    print(table(rows, cfg))
    print(f"wrote {out / 'step_length.csv'} and {out / 'step_length.png'}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
