"""Calibration of the human-driver model: Base traffic versus merging (or exiting) density.

The paper's Base (no equipped vehicle) shows near collisions that grow with the merging
density and a breakdown of mean speed at the top densities while the lowest density
flows freely. This study runs Base episodes of one driver preset
(``saint_torchrl.DRIVER_PRESETS``) for several inflows and seeds, prints a table and
the calibration criteria (pass/fail each), and writes ``calibration.png`` and
``calibration.csv`` (``calibration_offramp.*`` for the off-ramp) under ``--out-dir``.

On the on-ramp the criteria are those of ``docs/calibration.md``: the lightest merging
flows freely, heavy merging breaks the mainline down, near collisions grow with merging,
real collisions are rare at the default merging inflow, and the mainline without
merging flows. On the off-ramp the inflow swept is the exiting one and the checks are
free flow at the lightest and a breakdown at the top exiting inflow.

    python studies/calibrate_base.py --workers 1                      # the committed figure
    python studies/calibrate_base.py --scenario offramp --workers 1   # the off-ramp check
    python studies/calibrate_base.py --driver v1 --out-dir /tmp/v1    # the first calibration
    python studies/calibrate_base.py --seeds 1 --episode-length 120   # a quick look
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl import HumanDriver, TrafficDemand
from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import EPISODE_LENGTH
from saint_torchrl.reproduction.studies import check_study, fixed_policy, read_rows, run_grid  # torch-free


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" (sweeps the merging inflow) or "offramp" (sweeps the exiting inflow)
    driver: str = "paper-regime"  # human-driver preset: a name in saint_torchrl.DRIVER_PRESETS
    merge_inflows: tuple[float, ...] = (0.0, 200.0, 600.0, 1000.0, 1200.0, 1400.0, 1800.0, 2200.0)  # veh/h (onramp)
    exit_inflows: tuple[float, ...] = (0.0, 400.0, 800.0, 1200.0, 1600.0, 2000.0)  # veh/h (offramp; paper to 2000)
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    seeds: int = 5  # Base episodes per inflow
    first_seed: int = 1000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where the csv and png go
    plot_only: bool = False  # redraw the table, criteria and figure from the csv in out_dir (no SUMO)
    free_inflow: float = 200.0  # veh/h, light merging that must flow freely (offramp: lowest exiting inflow > 0)
    free_speed: float = 24.0  # m/s, the least mean speed of free flow (at free_inflow, and at 0 veh/h)
    heavy_inflow: float = 1800.0  # veh/h, heavy merging that must break the mainline down (offramp: top exit inflow)
    breakdown_ratio: float = 0.65  # the most mean speed at heavy_inflow may keep of that at free_inflow (onramp)
    exit_breakdown_ratio: float = 0.85  # the same for the top exiting inflow on the off-ramp
    collision_inflow: float = TrafficDemand.merge_inflow  # veh/h, where real collisions must be rare (default)
    max_collisions: float = 10.0  # real collisions per episode allowed at collision_inflow (mean over seeds)
    growth_rank: float = 0.7  # least Spearman rank correlation of near collisions with the inflow (over inflows > 0)


def base_episode(cfg: Config, inflow: float, seed: int) -> dict:
    """One Base episode's row of the csv."""
    # torch and TorchRL load in the worker processes that simulate: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import run_episode

    flow = {"merge_inflow": inflow} if cfg.scenario == "onramp" else {"exit_inflow": inflow}
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=0.0,
        seed=seed,
        mainline_inflow=cfg.mainline_inflow,
        episode_length=cfg.episode_length,
        driver=HumanDriver.preset(cfg.driver),
        **flow,
    )
    try:
        result = run_episode(env, fixed_policy(None))  # Base has no equipped vehicle: the actions reach no one
    finally:
        env.close()
    return {
        "driver": cfg.driver,
        "scenario": cfg.scenario,
        "inflow": inflow,
        "seed": seed,
        "near_collisions": int(result["near_collisions"]),
        "near_collision_events": int(result["near_collision_events"]),
        "collisions": int(result["collisions"]),
        "mean_speed": result["mean_speed"],
    }


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def criteria(cfg: Config, summary: dict[float, dict[str, float]]) -> list[tuple[str, float, str, bool]]:
    """(criterion, value, threshold, passed) for the sweep's means over seeds."""
    from saint_torchrl.reproduction.ranks import rank_correlation  # torch: not for --help

    def speed(inflow: float) -> float:
        if inflow not in summary:
            raise ValueError(f"the criteria need inflow {inflow:g} in the sweep, which has {sorted(summary)}")
        return summary[inflow]["mean_speed"]

    swept = sorted(m for m in summary if m > 0)
    near = [summary[m]["near_collisions"] for m in swept]
    rank = rank_correlation(swept, near)
    checks: list[tuple[str, float, str, bool]] = []
    if cfg.scenario == "onramp":
        free, heavy = speed(cfg.free_inflow), speed(cfg.heavy_inflow)
        collisions = summary[cfg.collision_inflow]["collisions"] if cfg.collision_inflow in summary else float("nan")
        checks += [
            (
                f"free flow: mean speed at {cfg.free_inflow:g} veh/h (m/s)",
                free,
                f">= {cfg.free_speed:g}",
                free >= cfg.free_speed,
            ),
            (
                f"breakdown: speed at {cfg.heavy_inflow:g} / speed at {cfg.free_inflow:g}",
                heavy / free,
                f"<= {cfg.breakdown_ratio:g}",
                heavy / free <= cfg.breakdown_ratio,
            ),
            (
                "near collisions grow: Spearman rank corr. with inflow",
                rank,
                f">= {cfg.growth_rank:g}",
                rank >= cfg.growth_rank,
            ),
            (
                f"rare collisions: real collisions at {cfg.collision_inflow:g} veh/h (per episode)",
                collisions,
                f"<= {cfg.max_collisions:g}",
                collisions <= cfg.max_collisions,
            ),
        ]
        if 0.0 in summary:
            alone = speed(0.0)
            checks.append(
                (
                    "mainline alone flows: mean speed at 0 veh/h (m/s)",
                    alone,
                    f">= {cfg.free_speed:g}",
                    alone >= cfg.free_speed,
                )
            )
    else:
        lightest, top = swept[0], swept[-1]
        free, heavy = speed(lightest), speed(top)
        checks += [
            (
                f"free flow: mean speed at {lightest:g} veh/h exiting (m/s)",
                free,
                f">= {cfg.free_speed:g}",
                free >= cfg.free_speed,
            ),
            (
                f"exiting breakdown: speed at {top:g} / speed at {lightest:g}",
                heavy / free,
                f"<= {cfg.exit_breakdown_ratio:g}",
                heavy / free <= cfg.exit_breakdown_ratio,
            ),
            (
                "near collisions grow: Spearman rank corr. with inflow",
                rank,
                f">= {cfg.growth_rank:g}",
                rank >= cfg.growth_rank,
            ),
        ]
    return checks


def check(cfg: Config) -> tuple[float, ...]:
    """The swept inflows, once every value is known good: nothing is simulated before this passes."""
    HumanDriver.preset(cfg.driver)  # an unknown name fails here
    if cfg.scenario not in ("onramp", "offramp"):
        raise ValueError(
            f"scenario must be 'onramp' or 'offramp', got {cfg.scenario!r} "
            f"(the roundabout's Base study is studies/roundabout_base.py)"
        )
    for name in ("seeds", "workers"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    if not cfg.episode_length > 0:
        raise ValueError(f"episode_length must be > 0 s, got {cfg.episode_length}")
    from saint_torchrl.environment.scenarios import Scenario

    scenario = Scenario.load(cfg.scenario)
    onramp = cfg.scenario == "onramp"
    flow, inflows = ("merge_inflow", cfg.merge_inflows) if onramp else ("exit_inflow", cfg.exit_inflows)
    if sum(inflow > 0 for inflow in inflows) < 2:  # the growth criterion ranks the inflows above 0
        raise ValueError(f"{flow}s must hold at least two inflows above 0 veh/h, got {list(inflows)}")
    for inflow in inflows:  # each swept demand as the env will build it
        TrafficDemand(mainline_inflow=cfg.mainline_inflow, **{flow: inflow}).validate(scenario)
    if onramp:  # the criteria read these points of the sweep
        for name in ("free_inflow", "heavy_inflow"):
            if getattr(cfg, name) not in inflows:
                raise ValueError(
                    f"{name}={getattr(cfg, name):g} veh/h must be one of merge_inflows {list(inflows)}: "
                    "the criteria compare the sweep's mean speeds there"
                )
    return inflows


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    inflows = check(cfg)
    out = Path(cfg.out_dir)
    stem = "calibration" if cfg.scenario == "onramp" else "calibration_offramp"
    if cfg.plot_only:
        rows = read_rows(out / f"{stem}.csv")
    else:
        jobs = [(cfg, m, cfg.first_seed + s) for m in inflows for s in range(cfg.seeds)]
        rows = run_grid(base_episode, jobs, workers=cfg.workers, path=out / f"{stem}.csv", progress=tqdm)

    flow = "merge" if cfg.scenario == "onramp" else "exit"
    print(f"driver {cfg.driver}: {HumanDriver.preset(cfg.driver)}")
    print(f"{flow + ' veh/h':>11} {'near coll. (mean)':>18} {'events':>8} {'collisions':>10} {'mean speed m/s':>15}")
    summary: dict[float, dict[str, float]] = {}
    for m in inflows:
        group = [r for r in rows if r["inflow"] == m]
        summary[m] = {
            key: _mean([r[key] for r in group])
            for key in ("near_collisions", "near_collision_events", "collisions", "mean_speed")
        }
        s = summary[m]
        print(
            f"{m:>11.0f} {s['near_collisions']:>18.1f} {s['near_collision_events']:>8.1f} {s['collisions']:>10.1f} "
            f"{s['mean_speed']:>15.2f}"
        )
    checks = criteria(cfg, summary)
    print("\ncriteria (means over seeds):")
    for name, value, threshold, passed in checks:
        print(f"  {'PASS' if passed else 'FAIL'}  {name}: {value:.3f} (needs {threshold})")
    print(f"{sum(p for *_, p in checks)}/{len(checks)} criteria pass")

    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw

    fig = Figure(figsize=(10, 4))
    ax_near, ax_speed = fig.subplots(1, 2)
    for m in inflows:
        group = [r for r in rows if r["inflow"] == m]
        ax_near.scatter([m] * len(group), [r["near_collisions"] for r in group], color="tab:red", alpha=0.6)
        ax_speed.scatter([m] * len(group), [r["mean_speed"] for r in group], color="tab:blue", alpha=0.6)
    ax_near.plot(list(inflows), [summary[m]["near_collisions"] for m in inflows], color="tab:red")
    ax_speed.plot(list(inflows), [summary[m]["mean_speed"] for m in inflows], color="tab:blue")
    label = "merging" if cfg.scenario == "onramp" else "exiting"
    ax_near.set(
        xlabel=f"{label} inflow (veh/h)",
        ylabel="near-collision vehicle-steps per episode",
        title=f"Base: safety vs {label} density",
    )
    ax_speed.set(
        xlabel=f"{label} inflow (veh/h)",
        ylabel="mean speed (m/s)",
        ylim=(0, 35),
        title=f"Base: efficiency vs {label} density",
    )
    fig.suptitle(
        f"{cfg.scenario}, driver {cfg.driver}, mainline {cfg.mainline_inflow:g} veh/h/lane, {cfg.seeds} seeds, "
        f"{cfg.episode_length:g} s episodes"
    )
    fig.tight_layout()
    fig.savefig(out / f"{stem}.png", dpi=120)
    print(f"wrote {out / (stem + '.png')} and {out / (stem + '.csv')}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
