"""Which gap does R_e reward, under each reading of "delay", when nothing learns?

R_e (the efficiency term of the ACC agent's reward) is +1 when the segment is not
congested. Its two readings (``saint_torchrl.method.rewards.EFFICIENCY_READINGS``):
``mainline_speed`` compares the segment length over the *mainline's* space-mean speed
with ``segment_length / congested_speed``; ``segment_delay`` compares the mean delay to
pass the segment of *every* vehicle on it (merging vehicles queued on the ramp included)
with the delay at the congested speed. This study runs Base and fixed-gap ACC traffic
(each commanded gap held for a whole episode) on the on-ramp for several penetration
rates and merging inflows, and reports the share of decisions with R_e = +1 under each
reading, the gap with the most R_e per condition, and the ramp's state beside them.

It writes ``efficiency_readings.csv`` and ``efficiency_readings.png`` under
``--out-dir`` and prints the table ``docs/efficiency_readings.md`` quotes.

    python studies/efficiency_readings.py --workers 1                     # the committed figure
    python studies/efficiency_readings.py --seeds 1 --episode-length 120  # a quick look
"""

from __future__ import annotations

import dataclasses
import itertools
from collections import defaultdict
from pathlib import Path

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl import TrafficDemand
from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.method.training_configs import EFFICIENCY_READINGS
from saint_torchrl.reproduction.studies import check_study, fixed_policy, read_rows, run_grid  # torch-free

MEASURED = {
    "mainline_speed": ("travel_time", "congested_travel_time"),
    "segment_delay": ("segment_delay", "congested_delay"),
}


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # catalogue scenario (on-ramp: merging inflows)
    gaps: tuple[float, ...] = (1.0, 5.0, 10.0, 15.0, 25.0)  # m, the commanded gaps held for an episode
    penetration_rates: tuple[float, ...] = (0.2, 0.8)  # shares of equipped vehicles (Base adds 0)
    merge_inflows: tuple[float, ...] = (200.0, 1200.0, 2200.0)  # veh/h from the on-ramp
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    seeds: int = 2  # traffic seeds per condition (the same seeds for every gap)
    first_seed: int = 3000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where efficiency_readings.csv and .png go
    plot_only: bool = False  # redraw the table and figure from out_dir/efficiency_readings.csv (no SUMO)


@dataclasses.dataclass(frozen=True)
class Job:
    penetration_rate: float
    gap: float  # 0: Base
    merge_inflow: float
    seed: int


def jobs(cfg: Config) -> list[Job]:
    base = [Job(0.0, 0.0, m, cfg.first_seed + s) for m in cfg.merge_inflows for s in range(cfg.seeds)]
    acc = [
        Job(p, g, m, cfg.first_seed + s)
        for p, g, m, s in itertools.product(cfg.penetration_rates, cfg.gaps, cfg.merge_inflows, range(cfg.seeds))
        if p > 0
    ]
    return base + acc


def run(cfg: Config, job: Job) -> dict:
    """One episode: the share of R_e = +1 under each reading and the traffic beside it."""
    # torch and TorchRL load in the worker processes that simulate: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment.traffic import FEATURES
    from saint_torchrl.reproduction import play_episode

    ramp_feature = FEATURES.index("non_mainline_density")
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=job.penetration_rate,
        merge_inflow=job.merge_inflow,
        mainline_inflow=cfg.mainline_inflow,
        episode_length=cfg.episode_length,
        driver=cfg.driver,
        seed=job.seed,
    )
    policy = fixed_policy(None if job.penetration_rate == 0 else job.gap)
    fast = defaultdict(list)
    speeds, delays, ramp_density = [], [], []
    try:
        for td, _ in play_episode(env, policy):
            traffic = td["next", "traffic"]
            for reading, (measured, congested) in MEASURED.items():
                fast[reading].append(float(traffic[measured]) <= float(traffic[congested]))
            speeds.append(float(traffic["mean_speed"]))
            delays.append(float(traffic["segment_delay"]))
            ramp_density.append(float(td["next", "observation"][ramp_feature]))
        backlog = env.simulation.statistic("vehicles.waiting")
    finally:
        env.close()
    return {
        "policy": "Base" if job.penetration_rate == 0 else f"gap {job.gap:g} m",
        "penetration_rate": job.penetration_rate,
        "gap": job.gap,
        "merge_inflow": job.merge_inflow,
        "seed": job.seed,
        **{f"fast_{reading}": float(np.mean(fast[reading])) for reading in MEASURED},
        "mean_speed": float(np.mean(speeds)),
        "mean_segment_delay": float(np.mean(delays)),
        "ramp_density": float(np.mean(ramp_density)),  # normalised feature 8 (veh/km/lane / 200)
        "backlog_end": backlog,
    }


def table(rows: list[dict], cfg: Config) -> str:
    """Markdown: per penetration and merging inflow, R_e's share of +1 per gap under each reading, and its best gap."""
    mean = defaultdict(list)
    for row in rows:
        mean[row["penetration_rate"], row["merge_inflow"], row["gap"]].append(row)
    gaps = "/".join(f"{g:g}" for g in cfg.gaps)
    lines = [
        f"| penetration | merge veh/h | reading | share of R_e = +1 at gaps {gaps} m | best gap m | Base |",
        "|---|---|---|---|---|---|",
    ]
    for rate, merge in itertools.product(cfg.penetration_rates, cfg.merge_inflows):
        for reading in EFFICIENCY_READINGS:
            shares = [np.mean([r[f"fast_{reading}"] for r in mean[rate, merge, g]]) for g in cfg.gaps]
            base = np.mean([r[f"fast_{reading}"] for r in mean[0.0, merge, 0.0]])
            best = cfg.gaps[int(np.argmax(shares))]
            cells = " / ".join(f"{s:.2f}" for s in shares)
            lines.append(f"| {rate:.0%} | {merge:g} | {reading} | {cells} | {best:g} | {base:.2f} |")
    return "\n".join(lines)


def plot(rows: list[dict], cfg: Config, path: Path) -> None:
    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw

    fig = Figure(figsize=(5 * len(cfg.merge_inflows), 8))
    axes = fig.subplots(2, len(cfg.merge_inflows), squeeze=False)
    for j, merge in enumerate(cfg.merge_inflows):
        for reading, style in zip(EFFICIENCY_READINGS, ("-", "--")):
            for rate, colour in zip(cfg.penetration_rates, ("tab:blue", "tab:red", "tab:green")):
                per_gap = [
                    [r for r in rows if (r["penetration_rate"], r["gap"], r["merge_inflow"]) == (rate, g, merge)]
                    for g in cfg.gaps
                ]
                share = [np.mean([r[f"fast_{reading}"] for r in members]) for members in per_gap]
                axes[0, j].plot(cfg.gaps, share, style, color=colour, marker="o", label=f"{reading}, {rate:.0%}")
                if reading == EFFICIENCY_READINGS[0]:
                    ramp = [np.mean([r["ramp_density"] * 200 for r in members]) for members in per_gap]
                    axes[1, j].plot(cfg.gaps, ramp, color=colour, marker="o", label=f"{rate:.0%}")
        axes[0, j].set(
            title=f"merging {merge:g} veh/h: share of R_e = +1", xlabel="commanded gap (m)", ylim=(-0.05, 1.05)
        )
        axes[1, j].set(title=f"merging {merge:g} veh/h: ramp density", xlabel="commanded gap (m)", ylabel="veh/km/lane")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(f"R_e with no learning: {cfg.scenario}, {cfg.seeds} seeds, {cfg.episode_length:g} s episodes")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110)


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "efficiency_readings.csv")
    else:
        jobs_ = [(cfg, job) for job in jobs(cfg)]
        rows = run_grid(run, jobs_, workers=cfg.workers, path=out / "efficiency_readings.csv", progress=tqdm)
    plot(rows, cfg, out / "efficiency_readings.png")
    print(table(rows, cfg))
    print(f"wrote {out / 'efficiency_readings.csv'} and {out / 'efficiency_readings.png'}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
