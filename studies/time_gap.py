"""Which ACC time gap tau? Headways, safety, throughput and merging at several tau, with no learning.

SUMO's ACC model holds a bumper gap of ``g + tau * v``: the ACC agent's action ``g`` (1-25 m,
the paper's) plus the time gap ``tau`` (``AccVehicle.time_headway``) times the speed. The
paper does not give ``tau``. At 0.1 s (the first choice) the 1-25 m actions mean 0.14-1.1 s
of time headway at 25 m/s, shorter than any real ACC offers (ISO 15622: the shortest
selectable time gap is at least 0.8 s). This study runs fixed-gap ACC traffic (each gap
held for a whole episode) beside Base on the on-ramp for several ``tau``, penetration rates
and merging inflows, and reports per condition:

* the time headway equipped followers hold at speed (median over equipped followers with
  a leader and at least 15 m/s, every sub-step), and at queue speeds (below 5 m/s);
* near-collision events (onsets) and real collisions;
* throughput (vehicles leaving the network per hour) and the insertion backlog;
* merging: the non-mainline (ramp) space-mean speed and density, and SUMO's teleports.

It writes ``time_gap.csv`` and ``time_gap.png`` under ``--out-dir`` and prints the table
``docs/time_gap.md`` quotes.

    python studies/time_gap.py --workers 1                        # the committed figure
    python studies/time_gap.py --seeds 1 --episode-length 120     # a quick look
"""

from __future__ import annotations

import dataclasses
import itertools
from collections import defaultdict
from pathlib import Path

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl import AccVehicle, TrafficDemand
from saint_torchrl.cli import flags_named, recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.reproduction.studies import (  # torch-free until a function simulates
    check_study,
    fixed_policy,
    near_collision_onsets,
    read_rows,
    record_episode,
    run_grid,
)

AT_SPEED, QUEUE_SPEED = 15.0, 5.0  # m/s: headways "at speed" above, "in a queue" below


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # catalogue scenario (on-ramp: merging inflows)
    time_gaps: tuple[float, ...] = (0.1, 0.6, 0.8, 1.0)  # s, the ACC's tau (AccVehicle.time_headway)
    gaps: tuple[float, ...] = (1.0, 10.0, 25.0)  # m, the commanded gaps held for an episode
    penetration_rates: tuple[float, ...] = (0.2, 0.8)  # shares of equipped vehicles (Base adds 0)
    merge_inflows: tuple[float, ...] = (200.0, 1200.0, 2200.0)  # veh/h from the on-ramp
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    seeds: int = 2  # traffic seeds per condition (the same seeds everywhere)
    first_seed: int = 4000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where time_gap.csv and time_gap.png go
    plot_only: bool = False  # redraw the table and figure from out_dir/time_gap.csv (no SUMO)


@dataclasses.dataclass(frozen=True)
class Job:
    time_gap: float  # 0: Base (no equipped vehicle)
    penetration_rate: float
    gap: float
    merge_inflow: float
    seed: int


def jobs(cfg: Config) -> list[Job]:
    seeds = [cfg.first_seed + s for s in range(cfg.seeds)]
    base = [Job(0.0, 0.0, 0.0, m, s) for m in cfg.merge_inflows for s in seeds]
    acc = [
        Job(tau, p, g, m, s)
        for tau, p, g, m, s in itertools.product(
            cfg.time_gaps, cfg.penetration_rates, cfg.gaps, cfg.merge_inflows, seeds
        )
        if p > 0
    ]
    return base + acc


def run(cfg: Config, job: Job) -> dict:
    """One episode: the row of ``time_gap.csv``."""
    # the env and the policies import torch: here, not at the top, so --help stays instant
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment.traffic import FEATURES

    ramp_speed_feature, ramp_density_feature = (
        FEATURES.index("non_mainline_speed"),
        FEATURES.index("non_mainline_density"),
    )
    acc = AccVehicle() if job.time_gap == 0 else dataclasses.replace(AccVehicle(), time_headway=job.time_gap)
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=job.penetration_rate,
        merge_inflow=job.merge_inflow,
        mainline_inflow=cfg.mainline_inflow,
        episode_length=cfg.episode_length,
        driver=cfg.driver,
        acc_vehicle=acc,
        seed=job.seed,
    )
    at_speed, in_queue, ramp_speed, ramp_density = [], [], [], []
    arrivals = [0]

    def measure(td) -> None:
        traffic = td["next", "traffic"]
        speed, gap, valid = traffic["speed"], traffic["gap"], traffic["valid"]
        equipped = traffic["equipped"].unsqueeze(0) & valid & gap.isfinite()
        headway = (gap / speed.clamp(min=1e-3)).numpy()
        at_speed.append(headway[(equipped & (speed >= AT_SPEED)).numpy()])
        in_queue.append(headway[(equipped & (speed < QUEUE_SPEED) & (speed > 0.1)).numpy()])
        arrivals[0] += int(traffic["arrivals"].sum())
        observation = td["next", "observation"]
        ramp_speed.append(float(observation[ramp_speed_feature]))
        ramp_density.append(float(observation[ramp_density_feature]))

    try:
        recording = record_episode(env, fixed_policy(None if job.penetration_rate == 0 else job.gap), each=measure)
        backlog = env.simulation.statistic("vehicles.waiting")
        teleports = env.simulation.statistic("teleports.total")
        speed_limit = env.scenario.speed_limit
    finally:
        env.close()
    at_speed_all, in_queue_all = np.concatenate(at_speed), np.concatenate(in_queue)
    return {
        "policy": "Base" if job.penetration_rate == 0 else f"ACC {job.penetration_rate:.0%} gap {job.gap:g} m",
        "time_gap": job.time_gap,
        "penetration_rate": job.penetration_rate,
        "gap": job.gap,
        "merge_inflow": job.merge_inflow,
        "seed": job.seed,
        "headway_at_speed": float(np.median(at_speed_all)) if at_speed_all.size else float("nan"),
        "headway_in_queue": float(np.median(in_queue_all)) if in_queue_all.size else float("nan"),
        "near_events": near_collision_onsets(recording),
        "collisions": int(recording["collisions"].sum()),
        "throughput_per_h": arrivals[0] * 3600.0 / cfg.episode_length,
        "backlog_end": backlog,
        "ramp_speed": float(np.mean(ramp_speed)) * speed_limit,
        "ramp_density": float(np.mean(ramp_density)) * 200.0,  # veh/km/lane (the feature's scale)
        "teleports": teleports,
    }


METRICS = (
    "headway_at_speed",
    "headway_in_queue",
    "near_events",
    "collisions",
    "throughput_per_h",
    "backlog_end",
    "ramp_speed",
    "ramp_density",
    "teleports",
)


def table(rows: list[dict]) -> str:
    """Markdown: the seed means per condition."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[row["time_gap"], row["policy"], row["merge_inflow"]].append(row)
    lines = ["| tau s | traffic | merge veh/h | " + " | ".join(METRICS) + " |", "|---|---|---|" + "---|" * len(METRICS)]
    for (tau, policy, merge), members in sorted(groups.items(), key=lambda item: (item[0][0], item[0][1], item[0][2])):
        cells = [f"{np.nanmean([m[k] for m in members]):.2f}" for k in METRICS]
        lines.append(f"| {tau:g} | {policy} | {merge:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], cfg: Config, path: Path) -> None:
    from matplotlib.figure import Figure  # only when drawing

    shown = ("headway_at_speed", "near_events", "collisions", "throughput_per_h", "ramp_speed", "ramp_density")
    fig = Figure(figsize=(15, 8.5))
    axes = fig.subplots(2, 3).ravel()
    merge = max(cfg.merge_inflows)
    colours = dict(zip(cfg.time_gaps, ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]))
    styles = dict(zip(cfg.penetration_rates, ["-", "--", ":"]))
    for ax, metric in zip(axes, shown):
        for tau, rate in itertools.product(cfg.time_gaps, cfg.penetration_rates):
            values = [
                np.nanmean(
                    [
                        r[metric]
                        for r in rows
                        if (r["time_gap"], r["penetration_rate"], r["gap"], r["merge_inflow"]) == (tau, rate, g, merge)
                    ]
                )
                for g in cfg.gaps
            ]
            ax.plot(cfg.gaps, values, styles[rate], color=colours[tau], marker="o", label=f"tau {tau:g} s, {rate:.0%}")
        base = np.nanmean([r[metric] for r in rows if r["time_gap"] == 0 and r["merge_inflow"] == merge])
        ax.axhline(base, color="0.4", linewidth=1, label="Base")
        ax.set(title=f"{metric} (merging {merge:g} veh/h)", xlabel="commanded gap g (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"ACC time gap with no learning: {cfg.scenario}, {cfg.seeds} seeds, {cfg.episode_length:g} s episodes")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110)


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    with flags_named(time_headway="time_gaps"):  # a bad tau fails here, before any run, named by this study's flag
        for tau in cfg.time_gaps:
            dataclasses.replace(AccVehicle(), time_headway=tau)
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "time_gap.csv")
    else:
        jobs_ = [(cfg, job) for job in jobs(cfg)]
        rows = run_grid(run, jobs_, workers=cfg.workers, path=out / "time_gap.csv", progress=tqdm)
    plot(rows, cfg, out / "time_gap.png")
    print(table(rows))
    print(f"wrote {out / 'time_gap.csv'} and {out / 'time_gap.png'}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
