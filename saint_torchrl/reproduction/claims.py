"""The paper's quantitative claims as data, and the engine that checks ours against them.

A :class:`Claim` names an experiment, a metric and what the paper says (a gain in %,
"up to", an average over the grid, or a direction). :func:`evaluate_claim` computes
ours from a sweep's finished runs, paired by traffic seed, with a 95 % paired-bootstrap
CI; :func:`judge` applies the mechanical rule (:data:`VERDICT_RULE`) and returns a
:class:`Verdict`: its :class:`VerdictClass` and a detail, whose text is the table's sentence;
:func:`claims_table` writes the table of ``REPRODUCTION.md`` (``recipes/report.py``) and
:func:`verdict_changes` the tally of two reports' verdicts side by side.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from pathlib import Path

import torch

from saint_torchrl.reproduction.bootstrap import (
    CONFIDENCE,
    HIGHER_IS_BETTER,
    RESAMPLES,
    agent_of,
    percentile_interval,
    relative_gain_samples,
    resample_indices,
)
from saint_torchrl.reproduction.experiments import OPTIONAL_EXPERIMENTS
from saint_torchrl.reproduction.plan import Points, SweepPlan, build_specs, points_of, selected_experiments
from saint_torchrl.reproduction.sweeps import load_results

__all__ = [
    "CLAIMS",
    "Claim",
    "VERDICT_RULE",
    "Verdict",
    "VerdictClass",
    "claim_points",
    "claim_verdicts",
    "claims_plan",
    "claims_table",
    "judge_claims",
    "evaluate_claim",
    "judge",
    "verdict",
    "verdict_changes",
]

SAFETY, SPEED, COMFORT = "near_collision_events", "mean_speed", "mean_abs_accel"
# safety by severity: the near-collision events whose follower moves at measures.AT_SPEED or faster
# (evaluation.SEVERITY_METRICS; not imported: that module loads the harness and its policies)
AT_SPEED_SAFETY = "near_collision_events_at_speed"
MIN_RUNS = 5  # fewer paired runs get no verdict: a bootstrap CI of 1-4 runs means little
MARGINAL = 1.0  # m/s: a "marginal" speed difference (the update-interval claim)


class VerdictClass(enum.Enum):
    """The class of a verdict under :data:`VERDICT_RULE`, best first; the value is the name the tally prints.

    Examples:
        >>> VerdictClass.PARTLY.value
        'partly (direction)'
        >>> [kind.name for kind in VerdictClass][-1]
        'NO_VERDICT'
    """

    REPRODUCED = "reproduced"
    PARTLY = "partly (direction)"
    INCONCLUSIVE = "inconclusive"
    NOT_REPRODUCED = "not reproduced"
    CONTRADICTED = "contradicted"
    NO_VERDICT = "no verdict"  # no runs, too few runs, or undefined


# why a claim gets no verdict: the whole text of a VerdictClass.NO_VERDICT verdict
NO_RUNS = "no runs"
NOT_TRAINED = "no runs (agents not trained)"
TOO_FEW_RUNS = f"too few runs (< {MIN_RUNS})"
UNDEFINED = "undefined (reference mean 0 in too many resamples)"
NO_VERDICT_REASONS = (NO_RUNS, NOT_TRAINED, TOO_FEW_RUNS, UNDEFINED)


@dataclasses.dataclass(frozen=True)
class Verdict:
    """A claim's verdict: its class and a detail; :attr:`text` (and ``str()``) is the claims table's sentence.

    A graded verdict's detail follows its class in parentheses (inside them for
    ``partly (direction)``, whose name has its own); a ``NO_VERDICT``'s detail is the reason,
    and the whole text. :meth:`parse` reads a text back, and refuses one it did not write.

    Examples:
        >>> str(Verdict(VerdictClass.PARTLY, "ours larger"))
        'partly (direction; ours larger)'
        >>> Verdict(VerdictClass.NOT_REPRODUCED, "no effect found").text
        'not reproduced (no effect found)'
        >>> Verdict.parse("inconclusive (consistent with the paper and with no effect)").kind
        <VerdictClass.INCONCLUSIVE: 'inconclusive'>
        >>> Verdict.parse("too few runs (< 5)")
        Verdict(kind=<VerdictClass.NO_VERDICT: 'no verdict'>, detail='too few runs (< 5)')
    """

    kind: VerdictClass
    detail: str = ""

    @property
    def text(self) -> str:
        """The sentence of the claims table's verdict column."""
        name = self.kind.value
        if self.kind is VerdictClass.NO_VERDICT:
            return self.detail or name
        if not self.detail:
            return name
        if name.endswith(")"):  # "partly (direction)": "partly (direction; ours larger)"
            return f"{name[:-1]}; {self.detail})"
        return f"{name} ({self.detail})"

    def __str__(self) -> str:
        return self.text

    @classmethod
    def parse(cls, text: str) -> Verdict:
        """The verdict whose :attr:`text` is ``text`` (e.g. a committed table's verdict column).

        Raises:
            ValueError: ``text`` is no verdict's text (a reworded or unknown sentence).
        """
        if text in NO_VERDICT_REASONS or text == VerdictClass.NO_VERDICT.value:
            return cls(VerdictClass.NO_VERDICT, "" if text == VerdictClass.NO_VERDICT.value else text)
        for kind in VerdictClass:
            name = kind.value
            if kind is VerdictClass.NO_VERDICT:
                continue
            if text == name:
                return cls(kind)
            opening = f"{name[:-1]}; " if name.endswith(")") else f"{name} ("
            if text.startswith(opening) and text.endswith(")") and len(text) > len(opening) + 1:
                return cls(kind, text[len(opening) : -1])
        raise ValueError(f"{text!r} is not the text of a verdict (classes: {[kind.value for kind in VerdictClass]})")


def _verdict_rule(min_runs: int, marginal: float) -> str:
    """The text of :data:`VERDICT_RULE` for a minimum of paired runs and a marginal difference (m/s)."""
    c = VerdictClass
    reproduced, not_reproduced, inconclusive = c.REPRODUCED.value, c.NOT_REPRODUCED.value, c.INCONCLUSIVE.value
    return (
        f"Verdict rule (mechanical): *{reproduced}* when our {CONFIDENCE * 100:g} % CI contains the paper's "
        "number and excludes 0 (for a direction claim: excludes 0 on the claimed side); "
        f"*{inconclusive}* when it contains both; *{c.PARTLY.value}* when it excludes 0 on the paper's side "
        f"but misses its number (larger or smaller); *{not_reproduced}* when it contains 0 but not the "
        f"paper's number; *{c.CONTRADICTED.value}* when it excludes 0 on the other side. Gains are in % of "
        "the reference method's mean, positive = SAINT-ACC better; safety = near-collision events; comfort = "
        "mean |acceleration|; direction claims are differences in the metric's unit (m/s, events), and *≈ 0* "
        f"counts as {reproduced} when the CI lies within ±{marginal:g} m/s, *{not_reproduced}* when it lies "
        f"beyond, *{inconclusive}* otherwise. Fewer than {min_runs} paired runs get {c.NO_VERDICT.value}. "
        '"Up to" claims give our best grid point (a maximum over points, so biased upwards like the paper\'s).'
    )


VERDICT_RULE = _verdict_rule(MIN_RUNS, MARGINAL)


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of the paper. ``kind``: ``at`` (gain at ``x``), ``max`` ("up to": the best x), ``mean``
    (the average gain over x), ``direction`` (``metric`` at ``x`` minus at ``x_other``
    for one method must have ``sign``)."""

    text: str
    experiment: str
    metric: str
    kind: str
    paper: float | None = None  # % (gains) or the paper's number
    versus: str = "zhu"
    x: float | None = None
    x_other: float | None = None
    method: str = "saint"
    sign: int = 1

    def __post_init__(self):
        if self.kind not in ("at", "max", "mean", "direction"):
            raise ValueError(f"kind must be 'at', 'max', 'mean' or 'direction', got {self.kind!r}")
        if self.kind in ("at", "direction") and self.x is None:
            raise ValueError(f"a claim of kind {self.kind!r} needs x")
        if self.kind == "direction" and self.x_other is None:
            raise ValueError("a direction claim needs x_other")


CLAIMS = [
    *[
        Claim(
            f"on-ramp safety gain over Zhu at {int(x * 100)} % penetration (Table 2)",
            "penetration_on",
            SAFETY,
            "at",
            p,
            x=x,
        )
        for x, p in zip((0.05, 0.1, 0.2, 0.4, 0.8), (2.6, 8.5, 7.1, 27.7, 42.4))
    ],
    Claim("on-ramp safety gain over Zhu, average over the 5 penetration rates", "penetration_on", SAFETY, "mean", 17.5),
    Claim("on-ramp safety gain over Base, up to (at 80 %)", "penetration_on", SAFETY, "max", 99.2, "base"),
    Claim("on-ramp mean-speed gain over Base at 80 %", "penetration_on", SPEED, "at", 36.2, "base", x=0.8),
    Claim("on-ramp comfort gain over Zhu at 80 %", "penetration_on", COMFORT, "at", 18.2, x=0.8),
    *[
        Claim(
            f"on-ramp comfort of SAINT-ACC below Base's at {int(x * 100)} % (< 40 %)",
            "penetration_on",
            COMFORT,
            "at",
            None,
            "base",
            x=x,
            sign=-1,
        )
        for x in (0.05, 0.1, 0.2)
    ],
    Claim("off-ramp safety gain over Base, up to", "penetration_off", SAFETY, "max", 98.7, "base"),
    Claim("off-ramp safety gain over Zhu at 5 % (its maximum)", "penetration_off", SAFETY, "at", 13.8, x=0.05),
    Claim("off-ramp mean-speed gain over Base, up to", "penetration_off", SPEED, "max", 134.2, "base"),
    Claim("off-ramp mean-speed gain over Zhu, up to", "penetration_off", SPEED, "max", 6.82),
    Claim("off-ramp comfort gain over Base at 80 %", "penetration_off", COMFORT, "at", 40.2, "base", x=0.8),
    Claim("merging: safety gain over Base, up to", "merging", SAFETY, "max", 93.6, "base"),
    Claim("merging: safety gain over Zhu, up to", "merging", SAFETY, "max", 8.7),
    Claim("merging: mean-speed gain over Base, up to", "merging", SPEED, "max", 83.9, "base"),
    Claim("exiting: safety gain over Base, up to", "exiting", SAFETY, "max", 91.5, "base"),
    Claim("exiting: safety gain over Zhu at 2000 veh/h", "exiting", SAFETY, "at", 24.0, x=2000.0),
    Claim("exiting: mean-speed gain over Base, up to", "exiting", SPEED, "max", 11.8, "base"),
    Claim("exiting: mean-speed gain over Zhu, up to", "exiting", SPEED, "max", 4.1),
    Claim("exiting: comfort gain over Base, up to", "exiting", COMFORT, "max", 41.3, "base"),
    Claim("exiting: comfort gain over Zhu, up to", "exiting", COMFORT, "max", 7.6),
    # the paper's "17 % higher" is (26.9 - 22.3) / 26.9; as a gain over Zhu it is (22.3 - 26.9) / 22.3
    Claim(
        "latency: SAINT-ACC's decision is slower than Zhu's (26.9 vs 22.3 ms: gain over Zhu -20.6 %)",
        "latency",
        "decision_ms",
        "at",
        -20.6,
        x=0.0,
    ),
    Claim(
        "update interval: mean speed at 1 s minus at 10 s is positive",
        "interval",
        SPEED,
        "direction",
        x=1.0,
        x_other=10.0,
    ),
    Claim(
        "update interval: below 3 s the gain is marginal (speed at 1 s minus at 3 s)",
        "interval",
        SPEED,
        "direction",
        x=1.0,
        x_other=3.0,
        sign=0,
    ),
    Claim(
        "motivation: near collisions at TTC* = 0 s minus at 10 s is positive (small TTC* is less safe)",
        "motivation",
        SAFETY,
        "direction",
        x=0.0,
        x_other=10.0,
        method="fixed",
    ),
    Claim(
        "motivation: mean speed at TTC* = 0 s minus at 10 s is positive",
        "motivation",
        SPEED,
        "direction",
        x=0.0,
        x_other=10.0,
        method="fixed",
    ),
    # section 4.1 and the roundabout figure give no number: the direction of the gain, averaged
    # over the entry flows (not "up to", whose best point would favour a positive sign)
    Claim(
        "roundabout: SAINT-ACC raises mean speed over Base (section 4.1, roundabout figure; mean over entry flows)",
        "roundabout_entry_flow",
        SPEED,
        "mean",
        None,
        "base",
    ),
    # section 5's "ACC agent without the TTC agent" (no number: "does not improve the performance
    # much"; "similar results for safety"), against the ACC agent trained with TTC* held at 4 s
    Claim(
        "ablation: SAINT-ACC raises mean speed over its ACC agent trained without the TTC agent "
        "(TTC* held at 4 s; on-ramp, mean over penetration rates)",
        "penetration_on",
        SPEED,
        "mean",
        None,
        "ablation_trained",
    ),
    Claim(
        "ablation: SAINT-ACC is safer than its ACC agent trained without the TTC agent "
        "(TTC* held at 4 s; on-ramp, mean over penetration rates)",
        "penetration_on",
        SAFETY,
        "mean",
        None,
        "ablation_trained",
    ),
]


def paired(
    points: Points, x: float | None, method: str, versus: str, metric: str, x_other: float | None = None
) -> tuple[torch.Tensor, torch.Tensor, list[tuple]]:
    """(candidate, reference) values on the seeds both finished, and each pair's agents (none without an ``x``)."""
    if x is None:
        return torch.empty(0, dtype=torch.float64), torch.empty(0, dtype=torch.float64), []
    mine = {r["seed"]: r for r in points.get((x, method), [])}
    theirs = {r["seed"]: r for r in points.get((x if x_other is None else x_other, versus), [])}
    seeds = sorted(set(mine) & set(theirs))
    return (
        torch.tensor([mine[s][metric] for s in seeds], dtype=torch.float64),
        torch.tensor([theirs[s][metric] for s in seeds], dtype=torch.float64),
        [agent_of(mine[s], theirs[s]) for s in seeds],
    )


def gain_samples(
    candidate: torch.Tensor, reference: torch.Tensor, metric: str, indices: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    return relative_gain_samples(candidate, reference, indices, higher_is_better=metric in HIGHER_IS_BETTER)


def evaluate_claim(claim: Claim, points: Points) -> dict:
    """Our number for ``claim`` with its 95 % paired-bootstrap CI, from the experiment's points."""
    generator = torch.Generator().manual_seed(0)
    xs = sorted({x for x, m in points if m == claim.method})
    if claim.kind == "direction":
        a, b, agents = paired(points, claim.x, claim.method, claim.method, claim.metric, claim.x_other)
        if not len(a):
            return {"ours": None}
        idx = resample_indices(agents, RESAMPLES, generator)
        diff = a - b
        low, high = percentile_interval(diff[idx].mean(-1))
        return {
            "ours": float(diff.mean()),
            "low": low,
            "high": high,
            "n": len(a),
            "unit": "",
            "where": f"{claim.x:g} vs {claim.x_other:g}",
        }
    if claim.kind in ("at", "max"):
        best = None
        for x in [claim.x] if claim.kind == "at" else xs:
            c, r, agents = paired(points, x, claim.method, claim.versus, claim.metric)
            if not len(c):
                continue
            idx = resample_indices(agents, RESAMPLES, generator)
            estimate, samples = gain_samples(c, r, claim.metric, idx)
            if not torch.isfinite(estimate):  # no relative gain where the reference mean is 0
                continue
            low, high = percentile_interval(samples)
            if best is None or float(estimate) > best["ours"]:
                best = {"ours": float(estimate), "low": low, "high": high, "n": len(c), "unit": "%", "where": x}
        return best or {"ours": None}
    if claim.kind == "mean":  # the average of the per-point gains, resampling seeds jointly
        if not xs:
            return {"ours": None}
        common = set.intersection(
            *({r["seed"] for r in points.get((x, m), [])} for x in xs for m in (claim.method, claim.versus))
        )
        subset = {key: [r for r in rs if r["seed"] in common] for key, rs in points.items()}
        pairs = [paired(subset, x, claim.method, claim.versus, claim.metric) for x in xs]
        n = len(common)
        if not n:
            return {"ours": None}
        idx = resample_indices(pairs[0][2], RESAMPLES, generator)  # a seed's agents are the same at every x
        estimates, resamples = zip(*(gain_samples(c, r, claim.metric, idx) for c, r, _ in pairs))
        low, high = percentile_interval(torch.stack(resamples).mean(0))
        return {
            "ours": float(torch.stack(estimates).mean()),
            "low": low,
            "high": high,
            "n": n,
            "unit": "%",
            "where": "mean of " + ", ".join(f"{x:g}" for x in xs),
        }
    raise ValueError(f"unknown claim kind {claim.kind!r}")


def judge(claim: Claim, result: dict) -> Verdict:
    """The mechanical verdict of :data:`VERDICT_RULE` for one claim's result (of :func:`evaluate_claim`)."""
    V = VerdictClass
    if result.get("ours") is None:
        return Verdict(V.NO_VERDICT, NO_RUNS)
    if result["n"] < MIN_RUNS:
        return Verdict(V.NO_VERDICT, TOO_FEW_RUNS)
    low, high = result["low"], result["high"]
    if not (math.isfinite(low) and math.isfinite(high)):
        return Verdict(V.NO_VERDICT, UNDEFINED)
    if claim.kind == "direction" or claim.paper is None:
        sign = claim.sign
        if sign == 0:  # "marginal": within MARGINAL of 0 (m/s)
            if -MARGINAL < low and high < MARGINAL:
                return Verdict(V.REPRODUCED)
            return Verdict(V.NOT_REPRODUCED if low >= MARGINAL or high <= -MARGINAL else V.INCONCLUSIVE)
        if (low > 0 and sign > 0) or (high < 0 and sign < 0):
            return Verdict(V.REPRODUCED)
        if (high < 0 and sign > 0) or (low > 0 and sign < 0):
            return Verdict(V.CONTRADICTED)
        return Verdict(V.INCONCLUSIVE)
    contains_paper, contains_zero = low <= claim.paper <= high, low <= 0 <= high
    if contains_paper and not contains_zero:
        return Verdict(V.REPRODUCED)
    if contains_paper:
        return Verdict(V.INCONCLUSIVE, "consistent with the paper and with no effect")
    if (low > 0 and claim.paper > 0) or (high < 0 and claim.paper < 0):
        return Verdict(V.PARTLY, f"ours {'larger' if abs(low) > abs(claim.paper) else 'smaller'}")
    if contains_zero:
        return Verdict(V.NOT_REPRODUCED, "no effect found")
    return Verdict(V.CONTRADICTED)


def verdict(claim: Claim, result: dict) -> str:
    """The text of :func:`judge`'s verdict (kept for callers that compare sentences)."""
    return judge(claim, result).text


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


def at_speed(claim: Claim) -> Claim | None:
    """The same safety claim counted in events at speed only (None for a claim on another metric)."""
    return dataclasses.replace(claim, metric=AT_SPEED_SAFETY) if claim.metric == SAFETY else None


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
