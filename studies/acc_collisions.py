"""Who crashes? Real collisions split by the collider (equipped or human), before and after the ACC fix.

SUMO's ACC model with SUMO's own ``collisionAvoidanceOverride`` (2 m/s) lets equipped
followers exceed the speed they can stop from, and SUMO inserts faster vehicles on top of
equipped ones near the lane start (its insertion check trusts the ACC's secure gap, which
is negative behind a faster vehicle). This study plays Base, Zhu and SAINT-ACC (the
committed agents of one training seed) at every penetration rate on the on-ramp, the
off-ramp and the roundabout, with the equipped vehicle of each ACC preset
(``saint_torchrl.environment.vehicles.ACC_PRESETS``: ``LEGACY_ACC`` before,
``DEFAULT_ACC`` after), and counts per episode, from the simulation's collision log
(``Simulation.collision_log``, one report per collision):

* real collisions whose collider (the follower that drove into the other) is equipped,
  and those whose collider is human (split by the victim: equipped or human);
* near-collision events (onsets), as ``run_episode`` counts them.

``--methods random`` plays a random gap and TTC* at every decision instead of an agent:
the stress test that found the crashes besides the override. With ``--gap-opening-rate``
above 0 it also plays a third variant, the default preset with the commanded gap opened at
most that many m/s (closing at once): the change ``docs/acc_collisions.md`` proposes for the
env, done here by a ``SumoSimulation`` subclass. Base has no equipped vehicle: its traffic
is the same at every nominal penetration rate and under every preset, so it runs once per
scenario and seed.

The agents were trained under ``"sumo-default"``. It writes ``acc_collisions.csv`` (one
row per episode) under ``--out-dir`` and prints the markdown table
``docs/acc_collisions.md`` quotes.

    python studies/acc_collisions.py                                  # the committed table
    python studies/acc_collisions.py --scenarios onramp --penetration-rates 0.8 --seeds 1
    python studies/acc_collisions.py --methods random --penetration-rates 0.8 --out-dir /tmp/stress
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections import defaultdict
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DECISION_INTERVAL, DEFAULT_DRIVER, EPISODE_LENGTH
from saint_torchrl.environment.vehicles import ACC_PREFIX, DEFAULT_ACC, LEGACY_ACC
from saint_torchrl.method.training_configs import DEFAULT_TTC_READING
from saint_torchrl.reproduction.studies import check_study, read_rows, run_grid  # torch-free

METHODS = ("base", "zhu", "saint", "random")  # "random": a random gap and TTC* at every decision (a stress test)
LABELS = {"base": "Base", "zhu": "Zhu", "saint": "SAINT-ACC", "random": "random gaps"}
RAMPED = "+gap ramp"  # suffix of the variant that opens the gap gradually


@dataclasses.dataclass
class Config:
    scenarios: tuple[str, ...] = ("onramp", "offramp", "roundabout")  # catalogue scenarios
    methods: tuple[str, ...] = ("base", "zhu", "saint")  # among "base", "zhu", "saint", "random" (random gaps)
    penetration_rates: tuple[float, ...] = (0.05, 0.1, 0.2, 0.4, 0.8)  # shares of equipped vehicles (paper)
    presets: tuple[str, ...] = (LEGACY_ACC, DEFAULT_ACC)  # ACC presets compared: before, after
    gap_opening_rate: float = 1.0  # m/s: also play the default preset opening the gap this slowly (0: do not)
    agent_seed: int = 0  # training seed of the agents (<method>-<scenario>-s<seed>-policy.pt, or its folder form)
    checkpoint_dir: str = f"docs/results/{DEFAULT_DRIVER}-{DEFAULT_TTC_READING}"  # where the policy files are
    seeds: int = 2  # traffic seeds per condition (the same seeds under every preset)
    first_seed: int = 10_000  # traffic seed of the first episode (training used seeds from 0)
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    workers: int = 2  # processes, one SUMO each
    out_dir: str = "docs"  # where acc_collisions.csv goes
    plot_only: bool = False  # print the table from out_dir/acc_collisions.csv again (no SUMO)


@dataclasses.dataclass(frozen=True)
class Job:
    scenario: str
    method: str
    penetration_rate: float  # 0 for Base
    variant: str  # an ACC preset, or the default preset + RAMPED ("" for Base: no equipped vehicle)
    seed: int


def variants(cfg: Config) -> list[str]:
    return [*cfg.presets, *([f"{DEFAULT_ACC}{RAMPED}"] if cfg.gap_opening_rate > 0 else [])]


def jobs(cfg: Config) -> list[Job]:
    out = []
    for scenario, method, s in itertools.product(cfg.scenarios, cfg.methods, range(cfg.seeds)):
        seed = cfg.first_seed + s
        if method == "base":
            out.append(Job(scenario, method, 0.0, "", seed))
            continue
        for rate, variant in itertools.product(cfg.penetration_rates, variants(cfg)):
            out.append(Job(scenario, method, rate, variant, seed))
    return out


def policy_file(cfg: Config, job: Job) -> Path:
    """The agents' policy file (``<method>-<scenario>-s<seed>-policy.pt``, or its folder form), as sweeps find it.

    Raises:
        FileNotFoundError: none in ``checkpoint_dir``, saying how to train it.
    """
    from saint_torchrl.reproduction.plan import SweepPlan, find_checkpoint  # torch: not for --help

    return find_checkpoint(SweepPlan(checkpoint_dir=cfg.checkpoint_dir), job.method, job.scenario, cfg.agent_seed)


def gap_ramp(rate: float, interval: float):
    """A libsumo simulation that opens the commanded gap at most ``rate`` m/s and closes it at once.

    The gap is set once per decision, so it grows by at most ``rate * interval`` metres per
    decision; the agent's command is unchanged (and so is what the observation reports).
    """
    from saint_torchrl.environment.sumo import SumoSimulation  # loads no torch, but not needed for --help

    class GapRampSimulation(SumoSimulation):
        def start(self, route_file, seed):
            super().start(route_file, seed)
            self.applied_gap = None  # the reset's initial gap is applied as it is

        def set_equipped_gap(self, gap):
            if self.applied_gap is not None and gap > self.applied_gap:
                gap = min(gap, self.applied_gap + rate * interval)
            self.applied_gap = gap
            super().set_equipped_gap(gap)

    return GapRampSimulation


def run(cfg: Config, job: Job) -> dict:
    """One episode: the row of ``acc_collisions.csv``."""
    # torch and TorchRL load in the worker processes that simulate: --help needs neither
    import torch

    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import base_policy, make_policy, run_episode

    torch.set_num_threads(1)
    preset = job.variant.removesuffix(RAMPED) or DEFAULT_ACC  # Base: no equipped vehicle, any preset
    backend = gap_ramp(cfg.gap_opening_rate, DECISION_INTERVAL) if job.variant.endswith(RAMPED) else "libsumo"
    if job.method in ("base", "random"):
        policy = base_policy if job.method == "base" else make_policy("random", seed=job.seed)
    else:
        policy = make_policy(job.method, policy_file(cfg, job))
    env = SumoHighwayEnv(
        job.scenario,
        penetration_rate=job.penetration_rate,
        episode_length=cfg.episode_length,
        driver=cfg.driver,
        acc_vehicle=preset,
        backend=backend,
        seed=job.seed,
    )
    start = time.perf_counter()
    try:
        metrics = run_episode(env, policy)
        log = list(env.simulation.collision_log)
    finally:
        env.close()
    equipped = [c.collider_type.startswith(ACC_PREFIX) for c in log]
    into_equipped = [c.victim_type.startswith(ACC_PREFIX) for c in log]
    return {
        "scenario": job.scenario,
        "method": job.method,
        "penetration_rate": job.penetration_rate,
        "acc": job.variant,
        "seed": job.seed,
        "agent_seed": cfg.agent_seed if job.method in ("zhu", "saint") else "",
        "collisions": len(log),
        "equipped_colliders": sum(equipped),
        "human_colliders": len(log) - sum(equipped),
        "human_into_equipped": sum(not e and v for e, v in zip(equipped, into_equipped)),
        "near_collision_events": int(metrics["near_collision_events"]),
        "mean_speed": metrics["mean_speed"],
        # every collision: time, collider type > victim type, speeds (m/s) and lane
        "collision_log": "; ".join(
            f"{c.time:.1f} {c.collider_type}>{c.victim_type} {c.collider_speed:.2f}>{c.victim_speed:.2f} {c.lane}"
            for c in log
        ),
        "wall_s": time.perf_counter() - start,
    }


def table(rows: list[dict], cfg: Config) -> str:
    """Markdown: per scenario, method and penetration rate, per episode (seed mean) under each variant:
    real collisions with an equipped / a human collider, and near-collision events."""
    names = variants(cfg)
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[row["scenario"], row["method"], row["penetration_rate"], row["acc"]].append(row)

    def mean(members: list[dict], key: str) -> float:
        return sum(m[key] for m in members) / len(members)

    header = (
        "| scenario | method | penetration | "
        + " | ".join(f"{v}: equipped / human colliders" for v in names)
        + " | "
        + " | ".join(f"{v}: near-collision events" for v in names)
        + " |"
    )
    lines = [header, "|---|---|---|" + "---|" * (2 * len(names))]
    for scenario, method in itertools.product(cfg.scenarios, cfg.methods):
        rates = [0.0] if method == "base" else cfg.penetration_rates
        for rate in rates:
            cells, near = [], []
            for name in names:
                members = groups.get((scenario, method, rate, "" if method == "base" else name), [])
                if not members:
                    cells.append("")
                    near.append("")
                    continue
                cells.append(f"{mean(members, 'equipped_colliders'):.1f} / {mean(members, 'human_colliders'):.1f}")
                near.append(f"{mean(members, 'near_collision_events'):.0f}")
            shown = "0 (any)" if method == "base" else f"{rate:.0%}"
            lines.append(f"| {scenario} | {LABELS[method]} | {shown} | " + " | ".join(cells + near) + " |")
    totals = []
    for name in names:
        members = [r for r in rows if r["acc"] == name]
        totals.append(
            f"{name}: {sum(r['equipped_colliders'] for r in members)} equipped / "
            f"{sum(r['human_colliders'] for r in members)} human colliders in {len(members)} episodes"
        )
    base = [r for r in rows if r["method"] == "base"]
    if base:
        totals.append(f"Base: {sum(r['collisions'] for r in base)} collisions in {len(base)} episodes")
    return "\n".join(lines) + "\n\nTotals: " + "; ".join(totals) + "."


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this study's flags, before any SUMO
    from saint_torchrl.environment.vehicles import AccVehicle

    for preset in cfg.presets:
        AccVehicle.preset(preset)  # an unknown preset fails now, listing the presets
    unknown = sorted(set(cfg.methods) - set(METHODS))
    if unknown:
        raise ValueError(f"methods must be among {METHODS}, got {unknown}")
    if cfg.gap_opening_rate < 0:
        raise ValueError(f"gap_opening_rate must be >= 0 m/s, got {cfg.gap_opening_rate}")
    out = Path(cfg.out_dir)
    if cfg.plot_only:
        rows = read_rows(out / "acc_collisions.csv")
    else:
        todo = jobs(cfg)
        for job in todo:
            if job.method in ("zhu", "saint"):
                policy_file(cfg, job)  # a missing one fails now, before any SUMO, saying how to train it
        rows = run_grid(
            run, [(cfg, job) for job in todo], workers=cfg.workers, path=out / "acc_collisions.csv", progress=tqdm
        )
    print(table(rows, cfg))
    print(f"wrote {out / 'acc_collisions.csv'}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
