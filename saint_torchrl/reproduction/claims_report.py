"""The claims report: every claim judged over a sweep's results, the claims table and the tally.

:func:`claim_verdicts` looks a finished sweep's runs up by run id (no simulation) and judges
each claim of :data:`~saint_torchrl.reproduction.claims.CLAIMS`; :func:`claims_table` writes the
table of ``REPRODUCTION.md`` (``recipes/report.py``) and :func:`verdict_changes` the tally of two
reports' verdicts side by side.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.reproduction.claims import (
    ABSOLUTE,
    AT_SPEED_SAFETY,
    CLAIMS,
    SAFETY_READINGS,
    Claim,
    evaluate_claim,
    judge,
    on_metric,
)
from saint_torchrl.reproduction.experiments import OPTIONAL_EXPERIMENTS
from saint_torchrl.reproduction.plan import Points, SweepPlan, build_specs, points_of, selected_experiments
from saint_torchrl.reproduction.results_file import load_results
from saint_torchrl.reproduction.verdicts import NOT_TRAINED, VERDICT_RULE, Verdict, VerdictClass

__all__ = [
    "claim_points",
    "claim_verdicts",
    "claims_plan",
    "claims_table",
    "judge_claims",
    "sweep_plan",
    "table_readings",
    "verdict_changes",
]


def claims_plan(plan: SweepPlan, runs: int | None = None) -> SweepPlan:
    """``plan`` widened to every claim's experiment and method, whatever subset its last call ran.

    A claim whose runs are missing then shows as such. An optional experiment (e.g. the
    roundabout's) is looked up when the sweep named it. ``runs``: runs per point, if not the plan's.
    The user's own agents (``agent``) are left out: no claim is about them, and they would limit
    "all" to the experiments they join.
    """
    optional = tuple(name for name in plan.experiments if name in OPTIONAL_EXPERIMENTS)
    return dataclasses.replace(
        plan, experiments=("all", *optional), methods=("all",), agent=(), runs=plan.runs if runs is None else runs
    )


def sweep_plan(results_dir: Path, runs: int | None = None) -> SweepPlan:
    """The plan that produced a finished sweep (its ``run_info.json``), widened to every claim's experiment.

    Raises:
        FileNotFoundError: no ``run_info.json`` and no ``runs`` to rebuild the plan with.
    """
    info = Path(results_dir) / "run_info.json"
    if info.is_file():
        plan = SweepPlan.from_dict(json.loads(info.read_text())["config"])
    elif runs is None:
        raise FileNotFoundError(
            f"results: {info} not found (the sweep has not finished once, or {results_dir} holds no sweep): give a "
            f"finished sweep's folder, or the sweep's --runs (and run from the checkout that holds its checkpoints)"
        )
    else:
        plan = SweepPlan()
    return claims_plan(plan, runs)


def claim_points(plan: SweepPlan, results_dir: Path) -> tuple[dict[str, Points], set[tuple[str, str]]]:
    """experiment -> its finished points, and the (experiment, method) pairs whose agents are not trained."""
    rows = load_results(results_dir / "results.jsonl")
    points: dict[str, Points] = {}
    untrained = set()  # e.g. a rerun under way: no runs either
    for name, experiment in selected_experiments(plan).items():
        specs = []
        for method in experiment.methods:  # one method at a time: one missing agent hides no other's runs
            try:
                built = build_specs(dataclasses.replace(plan, experiments=(name,), methods=(method,)))
            except FileNotFoundError:
                untrained.add((name, method))
                continue
            specs.extend(built[name][1])
        points[name] = points_of(specs, rows)
    return points, untrained


def _judged(claim: Claim, points: dict[str, Points], untrained: set[tuple[str, str]]) -> tuple[dict, Verdict]:
    # an optional experiment the plan does not run has no runs here
    result = evaluate_claim(claim, points.get(claim.experiment, {}))
    if {(claim.experiment, claim.method), (claim.experiment, claim.versus)} & untrained:
        return result, Verdict(VerdictClass.NO_VERDICT, NOT_TRAINED)
    return result, judge(claim, result)


def claim_verdicts(plan: SweepPlan, results_dir: Path, *, severity: bool = False) -> list[tuple[Claim, dict, Verdict]]:
    """Every claim of :data:`CLAIMS` with our result and its verdict, from a sweep's results (no simulation).

    Args:
        severity: judge each safety claim on its events at speed instead (:func:`at_speed`;
            its experiment's runs must all have the severity split, else it has no runs); the
            other claims as they are.
    """
    return judge_claims(*claim_points(plan, results_dir), severity=severity)


def judge_claims(
    points: dict[str, Points],
    untrained: set[tuple[str, str]],
    *,
    severity: bool = False,
    reading: str | None = None,
) -> list[tuple[Claim, dict, Verdict]]:
    """:func:`claim_verdicts` from a sweep's :func:`claim_points` (found once, judged several ways if need be).

    Args:
        severity: the safety claims on their events at speed (``reading=AT_SPEED_SAFETY``).
        reading: the safety claims on this metric instead of the paper's count (a key of
            :data:`~saint_torchrl.reproduction.claims.SAFETY_READINGS`); the other claims as they are.
            An experiment whose runs do not all have it has no runs under it.
    """
    reading = AT_SPEED_SAFETY if severity else reading
    checked = []
    for claim in CLAIMS:
        judged_claim = (on_metric(claim, reading) or claim) if reading else claim
        experiment_points = points.get(claim.experiment, {})
        rows = [row for point in experiment_points.values() for row in point]
        if judged_claim is not claim and not all(judged_claim.metric in row for row in rows):
            points_here = {**points, claim.experiment: {}}  # runs from before the reading existed: none to judge
        else:
            points_here = points
        result, judged = _judged(judged_claim, points_here, untrained)
        checked.append((claim, result, judged))
    return checked


def _cell(result: dict) -> tuple[str, int, str]:
    """A result as the table's "ours [95 % CI]", paired runs and where."""
    if result.get("ours") is None:
        return "—", 0, ""
    ours = f"{result['ours']:+.1f}{result['unit']} [{result['low']:+.1f}, {result['high']:+.1f}]"
    if result["unit"] == ABSOLUTE:  # "+3.0 [+1.0, +5.0] per run": the unit after the interval
        ours = f"{result['ours']:+.2f} [{result['low']:+.2f}, {result['high']:+.2f}]{ABSOLUTE}"
    where = result["where"]
    return ours, result["n"], f"{where:g}" if isinstance(where, float) else where


def table_readings(points: dict[str, Points]) -> tuple[str, ...]:
    """The safety readings a claims table shows: events at speed always (older tables had the column), the
    others of :data:`SAFETY_READINGS` where some run of the sweep has them (rows from before them have not)."""
    rows = [row for experiment in points.values() for point in experiment.values() for row in point]
    return tuple(m for m in SAFETY_READINGS if m == AT_SPEED_SAFETY or any(m in row for row in rows))


def claims_table(plan: SweepPlan, results_dir: Path, readings: tuple[str, ...] | None = None) -> str:
    """The markdown claims table of a finished sweep (no simulation: rows are looked up by run id).

    Safety claims get a verdict under each further reading (a column each): on near-collision events
    at speed only (the follower at 5 m/s or faster: queue creep left out), and on the time integrated
    TTC (TIT, in all and at speed) where the sweep's runs have them.

    Args:
        readings: the metrics of those columns (default: :func:`table_readings`).
    """
    found = claim_points(plan, results_dir)
    readings = table_readings(found[0]) if readings is None else readings
    lines = [
        "| # | claim (paper) | paper | ours [95 % CI] | paired runs | where | verdict | "
        + "".join(f"{SAFETY_READINGS[m]}: ours, verdict | " for m in readings)
        + "command |",
        "|---|---|---|---|---|---|---|" + "---|" * len(readings) + "---|",
    ]
    columns = zip(judge_claims(*found), *(judge_claims(*found, reading=m) for m in readings), strict=True)
    for number, ((claim, result, claim_verdict), *others) in enumerate(columns, 1):
        paper = f"{claim.paper:+g} %" if claim.paper is not None else {1: "> 0", -1: "< 0", 0: "≈ 0"}[claim.sign]
        ours, n, where = _cell(result)
        cells = []
        for _, other, other_verdict in others:
            if on_metric(claim, AT_SPEED_SAFETY) is None:
                cells.append("")
            elif other.get("ours") is None:
                cells.append("—")
            else:
                cells.append(f"{_cell(other)[0]} {other_verdict}")
        command = f"`evaluate.py --experiments {claim.experiment} --runs {plan.runs}`"
        lines.append(
            f"| {number} | {claim.text} | {paper} | {ours} | {n} | {where} | {claim_verdict} | "
            + "".join(f"{cell} | " for cell in cells)
            + f"{command} |"
        )
    lines += ["", VERDICT_RULE]
    return "\n".join(lines)


def verdict_changes(
    before: Sequence[Verdict | str], after: Sequence[Verdict | str], labels: tuple[str, str] = ("before", "after")
) -> str:
    """Markdown: how many claims fall in each verdict class in two reports, and which claims moved.

    ``before`` and ``after`` are the verdicts of :data:`CLAIMS` in order (claim ``i`` of both is
    the same claim), e.g. ``[v for _, _, v in claim_verdicts(plan, results_dir)]``, or their texts
    (a committed table's verdict column), read back by :meth:`Verdict.parse`.

    Raises:
        ValueError: either side does not judge every claim, or holds a text that is no verdict's.
    """
    if not len(before) == len(after) == len(CLAIMS):
        raise ValueError(
            f"before and after must each judge the {len(CLAIMS)} claims, got {len(before)} and {len(after)} verdicts"
        )
    sides = [[v if isinstance(v, Verdict) else Verdict.parse(v) for v in side] for side in (before, after)]
    tally = [[sum(v.kind is kind for v in side) for kind in VerdictClass] for side in sides]
    lines = [
        f"| verdict | {labels[0]} | {labels[1]} |",
        "|---|---|---|",
        *(f"| {kind.value} | {tally[0][i]} | {tally[1][i]} |" for i, kind in enumerate(VerdictClass)),
    ]
    moved = [
        f"| {number} | {claim.text} | {old} | {new} |"
        for number, (claim, old, new) in enumerate(zip(CLAIMS, *sides, strict=True), 1)
        if old.kind is not new.kind
    ]
    if moved:
        lines += ["", f"| # | claim | {labels[0]} | {labels[1]} |", "|---|---|---|---|", *moved]
    else:
        lines += ["", "No claim changed class."]
    return "\n".join(lines)
