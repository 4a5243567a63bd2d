"""What it would take to settle claims 1-3: agents and paired runs for 80 % power, and their cost.

    python recipes/power.py                                  # docs/reproduction-fidelity -> docs/power.md
    python recipes/power.py --claims 1 2 3 4 5 --power 0.9 --out /tmp/power.md

From a finished sweep's results (no simulation), per claim (a gain at one point): the
variance components of its paired gain on the claim's relative scale, between agent pairs
and between paired runs of one pair (``saint_torchrl.reproduction.power_analysis``), for the claim's
metric and, for comparison, for the near-collision events at speed and the mean speed at the
same point; the cheapest design (agents per method, paired runs per agent) whose t-test on
agent-pair means finds the paper's gain with ``--power``; and its cost on this machine:
trainings (the mean wall time of the training summaries in ``--policy-dir``, per method,
``--workers`` side by side) and runs (the mean ``wall_s`` of the point's rows, likewise).
The claims together share their agents: one training per agent and method serves every point.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.power_analysis import (  # numpy only
    Components,
    Design,
    design_power,
    required_design,
    required_runs,
)

if TYPE_CHECKING:  # torch-bound: imported in claim_rows, after the command line is parsed
    from saint_torchrl.reproduction.claims import Claim

COMPARED = ("near_collision_events_at_speed", "mean_speed")  # beside each claim's metric, at the same point


@dataclasses.dataclass
class Config:
    results: str = "docs/reproduction-fidelity/results.jsonl"  # a finished sweep's results (run_info.json beside it)
    policy_dir: str = "docs/results/iso-time-gap-segment-delay"  # the agents' <method>-<scenario>-s<seed>-summary.json
    claims: tuple[int, ...] = (1, 2, 3)  # claim numbers (REPRODUCTION.md's table), each a gain at one swept point
    power: float = 0.8  # the power to reach at the paper's gain
    confidence: float = 0.95  # the two-sided test's confidence
    workers: int = 2  # trainings or runs side by side (as their wall times were measured)
    day_hours: float = 24.0  # the budget a design's cost is compared with, hours
    max_agents: int = 2000  # the most agents per method a design may have
    out: str = "docs/power.md"  # the Markdown file written (the tables and how they were made)


@dataclasses.dataclass
class Row:
    """One claim's metric at its point: our gain, its components and what a paired design costs there."""

    number: int  # the claim's
    claim: Claim
    metric: str
    ours: dict  # evaluate_claim's result on this metric
    reference_mean: float  # per run, the reference method's
    parts: Components | None  # None: no relative gain (reference mean 0)
    agent_hours: float  # one agent per method trained, the workers side by side
    run_hours: float  # one paired run (a run per method), the workers side by side
    trained: int  # agent pairs behind the point's runs (trained already)
    pairs: int  # paired runs at the point

    @property
    def paper(self) -> float:
        return float(self.claim.paper or 0.0)

    def cost(self, design: Design) -> float:
        return design.agents * self.agent_hours + design.runs * self.run_hours


def training_seconds(policy_dir: Path, method: str, scenario: str) -> float:
    """The mean wall time of a method's trainings on a scenario, from their summaries."""
    files = sorted(policy_dir.glob(f"{method}-{scenario}-s*-summary.json"))
    if not files:
        raise FileNotFoundError(f"no {method}-{scenario}-s*-summary.json in {policy_dir}: give --policy-dir")
    return sum(json.loads(f.read_text())["wall_time_s"] for f in files) / len(files)


def claim_rows(cfg: Config) -> tuple[list[Row], dict[int, tuple[str, str]]]:
    """The table's rows, and per claim number its experiment's scenario and swept setting."""
    # torch (the claims' bootstrap, the sweep's specs) loads here, once the command line is parsed
    from saint_torchrl.reproduction.bootstrap import HIGHER_IS_BETTER
    from saint_torchrl.reproduction.claims import CLAIMS, evaluate_claim, paired
    from saint_torchrl.reproduction.claims_report import claims_plan
    from saint_torchrl.reproduction.plan import build_specs, points_of
    from saint_torchrl.reproduction.power_analysis import gain_components
    from saint_torchrl.reproduction.results_file import load_results
    from saint_torchrl.reproduction.sweep_plan import SweepPlan

    bad = [n for n in cfg.claims if not 1 <= n <= len(CLAIMS) or CLAIMS[n - 1].kind != "at" or not CLAIMS[n - 1].paper]
    if bad or not cfg.claims:
        raise ValueError(f"claims must be numbers in [1, {len(CLAIMS)}] of gains at one point, got {cfg.claims}")
    info = Path(cfg.results).parent / "run_info.json"
    if not info.is_file():
        raise FileNotFoundError(f"{info} not found: --results must be a finished sweep's results.jsonl")
    plan, results = claims_plan(SweepPlan.from_dict(json.loads(info.read_text())["config"])), load_results(cfg.results)
    rows, where = [], {}
    for number in cfg.claims:
        claim = CLAIMS[number - 1]
        methods, specs = (claim.method, claim.versus), []
        for method in methods:
            plan_here = dataclasses.replace(plan, experiments=(claim.experiment,), methods=(method,))
            experiment, built = build_specs(plan_here)[claim.experiment]
            specs.extend(built)
            where[number] = (experiment.scenario, experiment.x)
        points = points_of(specs, results)
        seconds = sum(training_seconds(Path(cfg.policy_dir), m, where[number][0]) for m in methods)
        x = claim.x
        assert x is not None  # a claim of kind "at" has its point
        runs = [r for m in methods for r in points.get((x, m), [])]
        if not runs:
            raise ValueError(f"claims: claim {number} has no runs in {cfg.results}")
        for metric in (claim.metric, *COMPARED):
            c, r, agents = paired(points, x, claim.method, claim.versus, metric)
            defined = len(r) > 1 and float(r.mean()) != 0
            higher = metric in HIGHER_IS_BETTER
            parts = gain_components(c.tolist(), r.tolist(), agents, higher_is_better=higher)[1] if defined else None
            ours = evaluate_claim(dataclasses.replace(claim, metric=metric), points)
            hours = (
                seconds / cfg.workers / 3600,
                2 * sum(row["wall_s"] for row in runs) / len(runs) / cfg.workers / 3600,
            )
            rows.append(Row(number, claim, metric, ours, float(r.mean()), parts, *hours, len(set(agents)), len(r)))
    return rows, where


def joint_design(rows: list[Row], parts: list[Components], cfg: Config) -> tuple[int, list[int], float] | None:
    """The cheapest number of agents shared by the rows' points and each point's runs per agent, with its hours."""
    best, agent_hours = None, max(row.agent_hours for row in rows)
    for agents in range(2, cfg.max_agents + 1):
        if best is not None and agents * agent_hours > best[2]:
            break
        runs = [
            required_runs(r.paper, p, agents, power=cfg.power, confidence=cfg.confidence) for r, p in zip(rows, parts)
        ]
        if any(n is None for n in runs):
            continue
        found = [n for n in runs if n is not None]
        hours = agents * agent_hours + sum(agents * n * r.run_hours for r, n in zip(rows, found))
        if best is None or hours < best[2]:
            best = (agents, found, hours)
    return best


def interval(ours: dict) -> str:
    if ours.get("ours") is None:
        return "undefined (reference mean 0)"
    bounds = f"[{ours['low']:+.1f}, {ours['high']:+.1f}]" if math.isfinite(ours["low"]) else "[undefined]"
    return f"{ours['ours']:+.1f} % {bounds}"


def claims_table(rows: list[Row], cfg: Config) -> list[str]:
    table = [
        f"| claim | metric | x | paper | reference mean per run | ours [95 % CI] | σ_b (%) | σ_w (%) | agents × runs "
        f"per agent = runs per point ({cfg.power * 100:g} % power at the paper's gain) | its power "
        f"| cost from scratch (h) | under {cfg.day_hours:g} h |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        cells = [str(row.number), f"`{row.metric}`", f"{row.claim.x:g}", f"{row.paper:+.1f} %"]
        cells += [f"{row.reference_mean:.4g}", interval(row.ours)]
        if row.parts is None:
            table.append("| " + " | ".join([*cells, "", "", "", "", "", ""]) + " |")
            continue
        design = required_design(
            row.paper,
            row.parts,
            power=cfg.power,
            confidence=cfg.confidence,
            agent_cost=row.agent_hours,
            run_cost=row.run_hours,
            max_agents=cfg.max_agents,
        )
        cells += [f"{math.sqrt(row.parts.between):.1f}", f"{math.sqrt(row.parts.within):.1f}"]
        if design is None:
            cells += [f"none within {cfg.max_agents} agents", "", "", "no"]
        else:
            cost = row.cost(design)
            cells += [f"{design.agents} × {design.runs_per_agent} = {design.runs}", f"{design.power:.2f}"]
            cells += [f"{cost:.1f}", "yes" if cost < cfg.day_hours else "no"]
        table.append("| " + " | ".join(cells) + " |")
    return table


def main(cfg: Config) -> None:
    if not 0 < cfg.power < 1:
        raise ValueError(f"power must be in (0, 1), got {cfg.power}")
    if cfg.workers < 1 or cfg.max_agents < 2:
        raise ValueError(f"workers must be >= 1 and max_agents >= 2, got {cfg.workers} and {cfg.max_agents}")
    rows, where = claim_rows(cfg)
    table = claims_table(rows, cfg)
    own = [row for row in rows if row.metric == row.claim.metric and row.parts is not None]
    mine = [row.parts for row in own if row.parts is not None]
    pooled = Components(sum(p.between for p in mine) / len(mine), sum(p.within for p in mine) / len(mine))
    listed, trained = ", ".join(str(row.number) for row in own), min(row.trained for row in own)
    together = [
        f"| components | agents per method | runs per agent (claims {listed}) | runs per point | hours in all "
        f"| hours beyond the {trained} trained agents | under {cfg.day_hours:g} h | its power per claim if the "
        "components are the other row's |",
        "|---|---|---|---|---|---|---|---|",
    ]
    commands = []
    choices = (("each point's own", mine, [pooled] * len(own)), ("pooled", [pooled] * len(own), mine))
    for label, parts, other in choices:
        best = joint_design(own, parts, cfg)
        if best is None:
            together.append(f"| {label} | none within {cfg.max_agents} | | | | | no | |")
            continue
        agents, runs, hours = best
        new = hours - min(agents, trained) * max(row.agent_hours for row in own)
        powers = [design_power(r.paper, p, agents, n, confidence=cfg.confidence) for r, p, n in zip(own, other, runs)]
        together.append(
            f"| {label} | {agents} | {', '.join(map(str, runs))} | {', '.join(str(agents * n) for n in runs)} | "
            f"{hours:.1f} | {new:.1f} | {'yes' if new < cfg.day_hours else 'no'} | "
            f"{', '.join(f'{p:.2f}' for p in powers)} |"
        )
        commands.append((label, agents, runs, new))
    print("\n".join([*table, "", *together]))
    counts = [row for row in rows if row.metric == COMPARED[0]]
    events = ", ".join(f"{row.reference_mean * row.pairs:.0f} at {row.claim.x:g}" for row in counts)
    doc = [
        f"# What it would take to settle claims {listed}",
        "",
        f"Written by `python recipes/power.py` from `{cfg.results}` ({cfg.power * 100:g} % power, a two-sided "
        f"{cfg.confidence * 100:g} % test). A gain is in % of the reference's mean; σ_b is the spread of one agent "
        "pair's mean gain about the point's (between training seeds), σ_w that of one paired run's gain about its "
        "agent pair's (between traffic seeds), both from a one-way random-effects ANOVA (method of moments, σ_b² "
        "truncated at 0) of each paired run's delta-method influence on the ratio of means "
        "(`saint_torchrl.reproduction.power_analysis`). A design is A agents per method (A agent pairs: run i "
        "evaluates "
        "pair i mod A, as the sweeps deal them) and R paired runs per agent; its power is that of the t-test on "
        "the A pair means (A - 1 degrees of freedom, variance σ_b²/A + σ_w²/(A R)) to find the paper's gain. The "
        "design shown is the cheapest: trainings (A × the methods' mean training wall time from "
        f"`{cfg.policy_dir}`) plus runs (A R × two runs of the point's mean `wall_s`), {cfg.workers} side by side "
        "as they were measured (on a machine other work loaded: the costs are on the high side). The verdicts of "
        "`REPRODUCTION.md` come from the two-level bootstrap, close to this test but not it. The at-speed count "
        "and the mean speed are held to the same paper gain for comparison; no claim is about them here. The at-speed "
        f"count's reference had {events or 'no'} events in all its runs per point: its σ_w is about what Poisson "
        "counts give (√(2 / m) for m events a run), its σ_b rests on a handful of events (not an estimate to plan "
        "on), and its 40 runs per point can resolve no gain of the paper's size: that would take thousands of runs "
        "per point even if its agents did not differ.",
        "",
        *table,
        "",
        "The claims together, their agents shared (one training per agent and method serves every point; the runs "
        "are per point; whether it fits the budget counts the trainings beyond the agents trained already). With "
        "five agent pairs a point's σ_b² is rough (0 where the pairs' means spread no more than the traffic alone "
        "would make them), so the pooled row uses the points' mean components (σ_b² "
        f"{pooled.between:.0f}, σ_w² {pooled.within:.0f} %²).",
        "",
        *together,
    ]
    for label, agents, runs, new in commands:
        scenario = where[own[0].number][0]
        methods = " ".join(dict.fromkeys(m for row in own for m in (row.claim.method, row.claim.versus)))
        verdict = "under" if new < cfg.day_hours else "over"
        doc += ["", f"With {'the ' * (label == 'pooled')}{label} components: {new:.1f} h beyond the trained agents, "]
        doc[-1] += f"{verdict} {cfg.day_hours:g} h; "
        doc[-1] += "not started. The commands (trainings resume, sweeps skip the runs they have):"
        doc += ["", "```bash"]
        doc.append(
            f"python recipes/train_seeds.py --scenarios {scenario} --methods {methods} --seeds $(seq {trained} "
            f"{agents - 1}) --runs-dir runs/seeds-v2 --policy-dir {cfg.policy_dir}"
        )
        for row, n in zip(own, runs, strict=True):
            setting = where[row.number][1].replace("_", "-")
            doc.append(
                f"python recipes/evaluate.py --experiments {row.claim.experiment} --methods {methods} "
                f"--{setting}s {row.claim.x:g} --runs {agents * n} --checkpoint-dir {cfg.policy_dir} "
                f"--checkpoint-seeds $(seq 0 {agents - 1}) --workers {cfg.workers} --no-spacetime "
                f"--out-dir docs/reproduction-power/{row.claim.x:g}"
            )
        doc.append("```")
    Path(cfg.out).write_text("\n".join(doc) + "\n")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
