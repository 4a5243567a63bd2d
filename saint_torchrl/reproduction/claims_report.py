"""The claims report: every claim judged over a sweep's results, the claims table and the tally.

:func:`claim_verdicts` looks a finished sweep's runs up by run id (no simulation) and judges
each claim of :data:`~saint_torchrl.reproduction.claims.CLAIMS`; :func:`claims_table` writes the
table of ``REPRODUCTION.md`` (``recipes/report.py``) and :func:`verdict_changes` the tally of two
reports' verdicts side by side.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.reproduction.claims import AT_SPEED_SAFETY, CLAIMS, Claim, at_speed, evaluate_claim, judge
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
    points: dict[str, Points], untrained: set[tuple[str, str]], *, severity: bool = False
) -> list[tuple[Claim, dict, Verdict]]:
    """:func:`claim_verdicts` from a sweep's :func:`claim_points` (found once, judged both ways if need be)."""
    checked = []
    for claim in CLAIMS:
        judged_claim = (at_speed(claim) or claim) if severity else claim
        experiment_points = points.get(claim.experiment, {})
        rows = [row for point in experiment_points.values() for row in point]
        if judged_claim.metric == AT_SPEED_SAFETY and not all(AT_SPEED_SAFETY in row for row in rows):
            points_here = {**points, claim.experiment: {}}  # runs from before the split: no severity to judge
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
    where = result["where"]
    return ours, result["n"], f"{where:g}" if isinstance(where, float) else where


def claims_table(plan: SweepPlan, results_dir: Path) -> str:
    """The markdown claims table of a finished sweep (no simulation: rows are looked up by run id).

    Safety claims get a second verdict, on near-collision events at speed only (the follower at
    5 m/s or faster: queue creep left out), where the sweep's runs have the severity split.
    """
    lines = [
        "| # | claim (paper) | paper | ours [95 % CI] | paired runs | where | verdict "
        "| at speed: ours, verdict | command |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    found = claim_points(plan, results_dir)
    both = zip(judge_claims(*found), judge_claims(*found, severity=True), strict=True)
    for number, ((claim, result, claim_verdict), (_, fast, fast_verdict)) in enumerate(both, 1):
        paper = f"{claim.paper:+g} %" if claim.paper is not None else {1: "> 0", -1: "< 0", 0: "≈ 0"}[claim.sign]
        ours, n, where = _cell(result)
        if at_speed(claim) is None:
            severity = ""
        elif fast.get("ours") is None:
            severity = "—"
        else:
            severity = f"{_cell(fast)[0]} {fast_verdict}"
        command = f"`evaluate.py --experiments {claim.experiment} --runs {plan.runs}`"
        lines.append(
            f"| {number} | {claim.text} | {paper} | {ours} | {n} | {where} | {claim_verdict} | {severity} | {command} |"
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
