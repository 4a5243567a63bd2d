"""Which TTC* does R_TTC prefer, under each reading of FP / FN, when nothing learns?

With a fixed policy the TTC* changes nothing in the traffic (it only enters the
observation and the rewards), so one recorded episode serves every TTC* of the action
grid. This study records episodes of Base (penetration 0) and of fixed-gap ACC traffic
(``ConstantActions``) on the on-ramp for several penetration rates, merging inflows and
traffic seeds, keeps each decision's ``time_to_collision``, ``near_collision``,
``valid`` (the slots in use only), ``vehicle`` and ``collisions``, and scores them
offline for every TTC* in 0..10 s with the same functions ``TTCReward(reading=...)``
uses (:mod:`saint_torchrl.method.ttc_reward_readings`). It writes the per-episode R_TTC of every
(reading, TTC*) to ``docs/ttc_readings.csv``, the best TTC* per traffic condition and
reading (and R_TTC curves of a few conditions) to ``docs/ttc_threshold_readings.png``,
and prints the best-TTC* table (markdown) used in ``docs/ttc_readings.md``.

    python studies/ttc_readings.py                                # the committed figure (~10 min)
    python studies/ttc_readings.py --seeds 1 --episode-length 120  # a quick look

Recordings are cached under ``--cache-dir`` (one file per episode), so a rerun only
rescoring them starts no SUMO.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import tyro
from tqdm import tqdm

from saint_torchrl import TrafficDemand
from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DECISION_INTERVAL, DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.method.training_configs import PAPER_ALPHA, READINGS
from saint_torchrl.reproduction.studies import (  # torch-free until a function simulates or scores
    check_study,
    fixed_policy,
    read_rows,
    record_episode,
    run_grid,
    score_ttc_readings,
    ttc_thresholds,
)

# torch, TorchRL and matplotlib load in the functions that use them, so that --help needs none of them
if TYPE_CHECKING:
    import torch


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # catalogue scenario (on-ramp: merging inflows)
    penetration_rates: tuple[float, ...] = (0.2, 0.4, 0.8)  # shares of ACC vehicles (Base adds 0)
    gaps: tuple[float, ...] = (3.0, 10.0)  # m, the fixed commanded gaps of the ACC traffic
    merge_inflows: tuple[float, ...] = (200.0, 1200.0, 2200.0)  # veh/h from the on-ramp
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h/lane (paper)
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    seeds: int = 3  # traffic seeds per condition
    first_seed: int = 1000  # traffic seed of the first episode
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    readings: tuple[str, ...] = READINGS  # the readings of FP / FN to score
    workers: int = 1  # processes, one SUMO each
    plot_only: bool = False  # redraw the figure and table from out_dir/ttc_readings.csv (no SUMO, no scoring)
    cache_dir: str = "runs/ttc_readings"  # recorded episodes (reused when present)
    out_dir: str = "docs"  # where ttc_readings.csv and ttc_threshold_readings.png go


@dataclasses.dataclass(frozen=True)
class Condition:
    policy: str  # "base" or "gap<m>"
    penetration_rate: float
    merge_inflow: float

    @property
    def gap(self) -> float:
        """m, the ACC traffic's commanded gap (``"gap<m>"``)."""
        return float(self.policy[3:])

    @property
    def label(self) -> str:
        if self.policy == "base":
            return "Base"
        return f"ACC {self.policy[3:]} m, {self.penetration_rate:.0%}"


def conditions(cfg: Config) -> list[Condition]:
    base = [Condition("base", 0.0, m) for m in cfg.merge_inflows]
    acc = [
        Condition(f"gap{g:g}", p, m)
        for g, p, m in itertools.product(cfg.gaps, cfg.penetration_rates, cfg.merge_inflows)
        if p > 0
    ]
    return base + acc


def record(cfg: Config, condition: Condition, seed: int) -> dict[str, torch.Tensor]:
    """One episode's per-decision tensors (``studies.record_episode``), cached under ``cache_dir``."""
    import torch

    from saint_torchrl import SumoHighwayEnv

    path = Path(cfg.cache_dir) / (
        f"{cfg.scenario}-{condition.policy}-p{condition.penetration_rate:g}-m{condition.merge_inflow:g}"
        f"-main{cfg.mainline_inflow:g}-s{seed}-{cfg.episode_length:g}s-{cfg.driver}.pt"
    )
    if path.exists():
        return torch.load(path, weights_only=True)
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=condition.penetration_rate,
        seed=seed,
        merge_inflow=condition.merge_inflow,
        mainline_inflow=cfg.mainline_inflow,
        episode_length=cfg.episode_length,
        driver=cfg.driver,
    )
    try:
        recording = record_episode(env, fixed_policy(None if condition.policy == "base" else condition.gap))
    finally:
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(recording, path)
    return recording


def score_episode(cfg: Config, condition: Condition, seed: int) -> list[dict]:
    """One episode recorded (or loaded) and scored: a row per (reading, TTC*)."""
    import torch

    torch.set_num_threads(1)  # one core for SUMO and the scoring: the machine is shared
    recording = record(cfg, condition, seed)
    collisions = int(recording["collisions"].sum())
    near_steps = int((recording["near_collision"] & recording["valid"]).sum())
    rows = []
    for reading in cfg.readings:
        # the env default interval, which record() uses (only the predictive reading reads it)
        scores = score_ttc_readings(recording, reading, decision_interval=DECISION_INTERVAL)
        for i, threshold in enumerate(thresholds()):
            rows.append(
                {
                    "policy": condition.policy,
                    "penetration_rate": condition.penetration_rate,
                    "merge_inflow": condition.merge_inflow,
                    "seed": seed,
                    "reading": reading,
                    "ttc_threshold": threshold,
                    **{key: int(scores[key][i]) for key in ("fp", "fn", "tp")},
                    "collisions": collisions,
                    "near_collision_steps": near_steps,
                    "reward": float(scores["reward"][i]),
                }
            )
    return rows


@functools.cache
def thresholds() -> list[float]:
    """The action grid of TTC*, 0..10 s."""
    return ttc_thresholds().tolist()


def best_thresholds(rewards: np.ndarray) -> tuple[float, list[float]]:
    """(the best TTC*, every TTC* tied with it) of R_TTC over the grid (the smallest first)."""
    from saint_torchrl.method.ttc_reward_readings import best_thresholds as best_of_grid

    return best_of_grid(rewards, thresholds())


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    for reading in cfg.readings:
        if reading not in READINGS:
            raise ValueError(f"readings must be among {', '.join(READINGS)}; got {reading!r}")
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "ttc_readings.csv")
    else:
        jobs = [(cfg, c, cfg.first_seed + s) for c in conditions(cfg) for s in range(cfg.seeds)]
        rows = run_grid(score_episode, jobs, workers=cfg.workers, path=out / "ttc_readings.csv", progress=tqdm)
    # R_TTC per (reading, condition): one curve over the grid per seed
    curves: dict[tuple[str, Condition], list[np.ndarray]] = defaultdict(list)
    for (reading, condition, _), group in itertools.groupby(
        rows, key=lambda r: (r["reading"], Condition(r["policy"], r["penetration_rate"], r["merge_inflow"]), r["seed"])
    ):
        curves[reading, condition].append(np.array([r["reward"] for r in group], dtype=float))
    table = summarize(cfg, curves)
    plot(cfg, curves, out / "ttc_threshold_readings.png")
    print(table)
    print(f"wrote {out / 'ttc_threshold_readings.png'} from {out / 'ttc_readings.csv'}")


def summarize(cfg: Config, curves) -> str:
    """The markdown table: best TTC* of the seed-mean R_TTC (each seed's best in brackets)."""
    readings = [r for r in READINGS if r in cfg.readings]
    lines = [
        "| condition | merge veh/h | " + " | ".join(readings) + " |",
        "|---|---|" + "---|" * len(readings),
    ]
    for condition in conditions(cfg):
        cells = []
        for reading in readings:
            seeds = curves[reading, condition]
            best, tied = best_thresholds(np.mean(seeds, axis=0))
            per_seed = ", ".join(f"{best_thresholds(s)[0]:g}" for s in seeds)
            tie = f"-{tied[-1]:g}" if len(tied) > 1 else ""
            cells.append(f"{best:g}{tie} ({per_seed})")
        lines.append(f"| {condition.label} | {condition.merge_inflow:g} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("| reading | best at 0 s | best at 10 s | distinct bests | seeds agreeing (within 0.5 s) |")
    lines.append("|---|---|---|---|---|")
    for reading in readings:
        bests, agree, total = [], 0, 0
        for condition in conditions(cfg):
            seeds = curves[reading, condition]
            bests.append(best_thresholds(np.mean(seeds, axis=0))[0])
            per_seed = [best_thresholds(s)[0] for s in seeds]
            agree += max(per_seed) - min(per_seed) <= 0.5
            total += 1
        n = len(bests)
        zeros, tops = sum(b == 0 for b in bests), sum(b == thresholds()[-1] for b in bests)
        lines.append(f"| {reading} | {zeros}/{n} | {tops}/{n} | {len(set(bests))} | {agree}/{total} |")
    return "\n".join(lines)


def plot(cfg: Config, curves, path: Path) -> None:
    readings = [r for r in READINGS if r in cfg.readings]
    cols = 3
    rows = -(-len(readings) // cols)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5 * cols, 4.2 * 2 * rows))
    axes = fig.subplots(2 * rows, cols, squeeze=False)
    groups = defaultdict(list)
    for condition in conditions(cfg):
        groups[condition.policy, condition.penetration_rate].append(condition)
    colours = dict(zip(groups, ["0.3", "tab:blue", "tab:cyan", "tab:purple", "tab:red", "tab:orange", "tab:brown"]))
    markers = dict(zip(groups, "osD^v<>"))
    tops = [best_thresholds(np.mean(seeds, axis=0))[1][-1] for seeds in curves.values()]
    top = max(3.0, max(tops) + 0.5)  # the grid runs to 10 s; the axis stops above the largest best
    for i, reading in enumerate(readings):
        ax = axes[2 * (i // cols), i % cols]
        for j, (key, members) in enumerate(groups.items()):
            x = np.array([c.merge_inflow for c in members]) + (j - len(groups) / 2) * 15  # apart
            tied = [best_thresholds(np.mean(curves[reading, c], axis=0))[1] for c in members]
            low, high = np.array([t[0] for t in tied]), np.array([t[-1] for t in tied])
            ax.errorbar(
                x,
                low,
                yerr=[np.zeros_like(low), high - low],  # the bar: TTC* tied with the best
                marker=markers[key],
                color=colours[key],
                capsize=2,
                label=members[0].label,
            )
        ax.set(
            title=f"{reading}: best TTC* of 0..10 s (bar: ties)",
            xlabel="merging inflow (veh/h)",
            ylabel="best TTC* (s)",
            ylim=(-0.2, top),
        )
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    examples = [c for c in conditions(cfg) if c.merge_inflow in (min(cfg.merge_inflows), max(cfg.merge_inflows))]
    examples = [c for c in examples if c.policy == "base" or c.penetration_rate == max(cfg.penetration_rates)]
    for i, reading in enumerate(readings):
        ax = axes[2 * (i // cols) + 1, i % cols]
        for condition in examples:
            mean = np.mean(curves[reading, condition], axis=0)
            span = mean.max() - mean.min()
            ax.plot(
                thresholds(),
                (mean - mean.max()) / (span if span > 0 else 1.0),
                label=f"{condition.label}, {condition.merge_inflow:g} veh/h",
            )
        ax.set(
            title=f"{reading}: R_TTC vs TTC* (scaled to [-1, 0])",
            xlabel="TTC* (s)",
            ylabel="(R - max R) / (max R - min R)",
        )
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle(
        f"R_TTC = -{PAPER_ALPHA[0]:g} FP - {PAPER_ALPHA[1]:g} FN - {PAPER_ALPHA[2]:g} AC with no learning: "
        f"{cfg.scenario}, {cfg.seeds} seeds, {cfg.episode_length:g} s episodes (mean over seeds)"
    )
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
