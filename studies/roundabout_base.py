"""Base traffic on the roundabout versus the entry flow: near collisions at the entries, speed, teleports.

Base (no equipped vehicle, the paper-regime human driver) runs on the catalogue
roundabout (``envs/roundabout``) for several entry flows (veh/h entering at each of the
four arms, the default turning shares) and seeds. Near-collision events (a vehicle
entering a near-collision situation) are split by where the flagged vehicle is: on an
entry or exit road (the non-mainline part of the state) or in the ring (the mainline,
where a circulating vehicle closes on one that has just merged in front of it). The
study prints a table and its checks (pass/fail), and writes ``roundabout_base.csv``
and ``roundabout_base.png`` under ``--out-dir`` (the committed ones are in ``docs/``,
described in ``docs/roundabout.md``).

    python studies/roundabout_base.py                                  # the committed study (~1 min)
    python studies/roundabout_base.py --seeds 1 --episode-length 120   # a quick look
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl import HumanDriver, TrafficDemand
from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.reproduction.studies import check_study, fixed_policy, read_rows, run_grid  # torch-free


@dataclasses.dataclass
class Config:
    entry_inflows: tuple[float, ...] = (100.0, 200.0, 400.0, 600.0, 800.0, 1000.0)  # veh/h entering at each arm
    seeds: int = 3  # Base episodes per entry flow
    first_seed: int = 1000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s of simulated time per episode (paper: 7 min)
    driver: str = DEFAULT_DRIVER  # human-driver preset: a name in saint_torchrl.DRIVER_PRESETS
    out_dir: str = "docs"  # where roundabout_base.csv and roundabout_base.png go
    workers: int = 1  # processes, one SUMO each (the whole study takes about a minute in one)
    plot_only: bool = False  # redraw the table, checks and figure from out_dir/roundabout_base.csv (no SUMO)
    growth_rank: float = 0.9  # least Spearman rank correlation of entry near-collision events with the entry flow
    default_inflow: float = TrafficDemand.entry_inflow  # veh/h, where teleports and collisions must be absent


COLUMNS = (
    "near_collision_events",
    "entry_events",
    "ring_events",
    "collisions",
    "mean_speed",
    "ring_speed",
    "throughput",
    "teleports",
    "backlog",
)


def base_episode(cfg: Config, inflow: float, seed: int) -> dict:
    """One Base episode's counts, split between the entry/exit roads and the ring."""
    # torch and TorchRL load once there is an episode to simulate: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment import measures
    from saint_torchrl.reproduction import play_episode

    env = SumoHighwayEnv(
        "roundabout",
        penetration_rate=0.0,
        seed=seed,
        entry_inflow=inflow,
        episode_length=cfg.episode_length,
        driver=HumanDriver.preset(cfg.driver),
    )
    events = {"near_collision_events": 0, "entry_events": 0, "ring_events": 0}
    collisions = arrivals = decisions = 0
    speeds, ring_speeds = [], []
    previous = None
    try:
        for td, _ in play_episode(env, fixed_policy(None)):
            traffic = td["next", "traffic"]
            flags, mainline, valid = traffic["near_collision"], traffic["mainline"], traffic["valid"]
            onsets = measures.onsets(flags, previous)  # [K, S]: a vehicle entering a near collision
            previous = flags[-1]
            events["near_collision_events"] += int(onsets.sum())
            events["ring_events"] += int((onsets & mainline).sum())
            events["entry_events"] += int((onsets & valid & ~mainline).sum())
            collisions += int(traffic["collisions"].sum())
            arrivals += int(traffic["arrivals"].sum())
            speeds.append(float(traffic["mean_speed"]))
            ring = mainline[-1]
            if ring.any():  # the ring's space-mean speed at the interval's end (the state's feature 7)
                ring_speeds.append(float(traffic["speed"][-1][ring].mean()))
            decisions += 1
        teleports = env.simulation.statistic("teleports.total")
        backlog = env.simulation.statistic("vehicles.waiting")  # vehicles still waiting to enter at the end
    finally:
        env.close()
    return {
        "entry_inflow": inflow,
        "seed": seed,
        **events,
        "collisions": collisions,
        "mean_speed": float(np.mean(speeds)),
        "ring_speed": float(np.mean(ring_speeds)) if ring_speeds else float("nan"),
        "throughput": arrivals * 3600.0 / (decisions * env.decision_interval),
        "teleports": teleports,
        "backlog": backlog,
    }


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    HumanDriver.preset(cfg.driver)  # an unknown name fails here, before any SUMO starts
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "roundabout_base.csv")
    else:
        jobs = [(cfg, m, cfg.first_seed + s) for m in cfg.entry_inflows for s in range(cfg.seeds)]
        rows = run_grid(base_episode, jobs, workers=cfg.workers, path=out / "roundabout_base.csv", progress=tqdm)

    summary = {
        m: {key: float(np.mean([r[key] for r in rows if r["entry_inflow"] == m])) for key in COLUMNS}
        for m in cfg.entry_inflows
    }
    titles = ("events", "at entries", "in ring", "collisions", "speed", "ring speed", "veh/h out", "teleports")
    print(f"roundabout, Base, driver {cfg.driver}, {cfg.seeds} seeds x {cfg.episode_length:g} s (means)")
    print(f"{'entry veh/h':>11}" + "".join(f"{t:>11}" for t in (*titles, "backlog")))
    for m, s in summary.items():
        print(f"{m:>11.0f}" + "".join(f"{s[key]:>11.1f}" for key in COLUMNS))

    from saint_torchrl.reproduction.ranks import rank_correlation  # torch: not for --help

    flows = list(cfg.entry_inflows)
    rank = rank_correlation(flows, [summary[m]["entry_events"] for m in flows])
    speed_rank = rank_correlation(flows, [summary[m]["mean_speed"] for m in flows])
    default = summary.get(cfg.default_inflow)
    checks = [
        ("near collisions at the entries grow: Spearman vs entry flow", rank, f">= {cfg.growth_rank:g}"),
        ("mean speed falls: Spearman vs entry flow", speed_rank, f"<= {-cfg.growth_rank:g}"),
    ]
    passed = [rank >= cfg.growth_rank, speed_rank <= -cfg.growth_rank]
    if default is not None:
        checks += [
            (f"no teleports at the default {cfg.default_inflow:g} veh/h", default["teleports"], "== 0"),
            (f"no collisions at the default {cfg.default_inflow:g} veh/h", default["collisions"], "== 0"),
        ]
        passed += [default["teleports"] == 0, default["collisions"] == 0]
    print("\nchecks (means over seeds):")
    for (name, value, threshold), ok in zip(checks, passed):
        print(f"  {'PASS' if ok else 'FAIL'}  {name}: {value:.3f} (needs {threshold})")
    print(f"{sum(passed)}/{len(passed)} checks pass")

    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw

    fig = Figure(figsize=(10, 4))
    ax_near, ax_speed = fig.subplots(1, 2)
    for key, label, colour in (
        ("entry_events", "on entry/exit roads", "tab:red"),
        ("ring_events", "in the ring", "tab:orange"),
    ):
        ax_near.scatter([r["entry_inflow"] for r in rows], [r[key] for r in rows], color=colour, alpha=0.5, s=14)
        ax_near.plot(flows, [summary[m][key] for m in flows], color=colour, label=label)
    for key, label, colour in (("mean_speed", "all vehicles", "tab:blue"), ("ring_speed", "ring", "tab:cyan")):
        ax_speed.scatter([r["entry_inflow"] for r in rows], [r[key] for r in rows], color=colour, alpha=0.5, s=14)
        ax_speed.plot(flows, [summary[m][key] for m in flows], color=colour, label=label)
    ax_near.set(
        xlabel="entry flow (veh/h per arm)",
        ylabel="near-collision events per episode",
        title="Base: safety vs entry flow",
    )
    ax_speed.set(
        xlabel="entry flow (veh/h per arm)",
        ylabel="mean speed (m/s)",
        ylim=(0, 14),
        title="Base: efficiency vs entry flow",
    )
    ax_near.legend()
    ax_speed.legend()
    fig.suptitle(f"roundabout, driver {cfg.driver}, {cfg.seeds} seeds, {cfg.episode_length:g} s episodes")
    fig.tight_layout()
    fig.savefig(out / "roundabout_base.png", dpi=120)
    print(f"wrote {out / 'roundabout_base.png'} and {out / 'roundabout_base.csv'}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
