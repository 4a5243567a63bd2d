"""Calibration of the human-driver model: Base traffic versus merging density.

The paper's Base (no equipped vehicle) shows near collisions that grow with the merging
density and a breakdown of mean speed at the top densities while the lowest density
flows freely. This recipe runs Base episodes on the on-ramp for several merging
inflows and seeds, prints a table and writes ``docs/calibration.png`` and
``docs/calibration.csv``.

    python recipes/calibrate_base.py                      # the committed figure
    python recipes/calibrate_base.py --seeds 1 --episode-length 120   # a quick look
"""

from __future__ import annotations

import csv
import dataclasses
import multiprocessing as mp
from pathlib import Path

import tyro
from matplotlib.figure import Figure
from tqdm import tqdm

from saint_torchrl import SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment import EPISODE_LENGTH
from saint_torchrl.reproduction import base_policy, run_episode


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    merge_inflows: tuple[float, ...] = (200.0, 600.0, 1000.0, 1400.0, 1800.0, 2200.0)  # veh/h
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    seeds: int = 3  # Base episodes per merging inflow
    first_seed: int = 1000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where calibration.csv and calibration.png go


def base_episode(args: tuple[Config, float, int]) -> dict:
    cfg, merge_inflow, seed = args
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=0.0,
        seed=seed,
        merge_inflow=merge_inflow,
        mainline_inflow=cfg.mainline_inflow,
        episode_length=cfg.episode_length,
    )
    try:
        result = run_episode(env, base_policy)  # Base has no equipped vehicle: the actions reach no one
    finally:
        env.close()
    return {
        "merge_inflow": merge_inflow,
        "seed": seed,
        "near_collisions": int(result["near_collisions"]),
        "collisions": int(result["collisions"]),
        "mean_speed": result["mean_speed"],
    }


def main(cfg: Config) -> None:
    jobs = [(cfg, m, cfg.first_seed + s) for m in cfg.merge_inflows for s in range(cfg.seeds)]
    with mp.get_context("spawn").Pool(cfg.workers) as pool:
        rows = list(tqdm(pool.imap(base_episode, jobs), total=len(jobs), desc="Base episodes"))
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "calibration.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"{'merge veh/h':>11} {'near coll. (mean)':>18} {'collisions':>10} {'mean speed m/s':>15}")
    summary = []
    for m in cfg.merge_inflows:
        group = [r for r in rows if r["merge_inflow"] == m]
        near = [r["near_collisions"] for r in group]
        speed = [r["mean_speed"] for r in group]
        coll = [r["collisions"] for r in group]
        summary.append((m, near, speed))
        print(
            f"{m:>11.0f} {sum(near) / len(near):>18.1f} {sum(coll) / len(coll):>10.1f} {sum(speed) / len(speed):>15.2f}"
        )

    fig = Figure(figsize=(10, 4))
    ax_near, ax_speed = fig.subplots(1, 2)
    for m, near, speed in summary:
        ax_near.scatter([m] * len(near), near, color="tab:red", alpha=0.6)
        ax_speed.scatter([m] * len(speed), speed, color="tab:blue", alpha=0.6)
    ax_near.plot([s[0] for s in summary], [sum(s[1]) / len(s[1]) for s in summary], color="tab:red")
    ax_speed.plot([s[0] for s in summary], [sum(s[2]) / len(s[2]) for s in summary], color="tab:blue")
    ax_near.set(
        xlabel="merging inflow (veh/h)",
        ylabel="near-collision vehicle-steps per episode",
        title="Base: safety vs merging density",
    )
    ax_speed.set(
        xlabel="merging inflow (veh/h)",
        ylabel="mean speed (m/s)",
        ylim=(0, 35),
        title="Base: efficiency vs merging density",
    )
    fig.suptitle(
        f"{cfg.scenario}, mainline {cfg.mainline_inflow:g} veh/h/lane, {cfg.seeds} seeds, "
        f"{cfg.episode_length:g} s episodes"
    )
    fig.tight_layout()
    fig.savefig(out / "calibration.png", dpi=120)
    print(f"wrote {out / 'calibration.png'} and {out / 'calibration.csv'}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
