"""The paper's quantitative claims as data, and our number and verdict for each.

A :class:`Claim` names an experiment, a metric and what the paper says (a gain in %,
"up to", an average over the grid, or a direction). :func:`evaluate_claim` computes
ours from a sweep's finished runs, paired by traffic seed, with a 95 % paired-bootstrap
CI; :func:`judge` applies the mechanical rule (:data:`~saint_torchrl.reproduction.verdicts.VERDICT_RULE`)
and returns a :class:`~saint_torchrl.reproduction.verdicts.Verdict`.
:mod:`saint_torchrl.reproduction.claims_report` judges every claim over a sweep's results
and writes the tables of ``REPRODUCTION.md``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from saint_torchrl.reproduction.bootstrap import (
    HIGHER_IS_BETTER,
    RESAMPLES,
    agent_of,
    percentile_interval,
    relative_gain_samples,
    resample_indices,
)
from saint_torchrl.reproduction.plan import Points
from saint_torchrl.reproduction.verdicts import (
    ABSOLUTE_DETAIL,
    ABSOLUTE_DIRECTION,
    ABSOLUTE_NONE,
    MARGINAL,
    MIN_RUNS,
    NO_RUNS,
    TOO_FEW_RUNS,
    UNDEFINED,
    Verdict,
    VerdictClass,
)

__all__ = [
    "ABSOLUTE",
    "AT_SPEED_SAFETY",
    "CLAIMS",
    "SAFETY_READINGS",
    "TIT_AT_SPEED",
    "TIT_SAFETY",
    "Claim",
    "at_speed",
    "evaluate_claim",
    "judge",
    "on_metric",
    "verdict",
]

SAFETY, SPEED, COMFORT = "near_collision_events", "mean_speed", "mean_abs_accel"
# safety by severity: the near-collision events whose follower moves at measures.AT_SPEED or faster
# (evaluation.SEVERITY_METRICS; not imported: that module loads the harness and its policies)
AT_SPEED_SAFETY = "near_collision_events_at_speed"
# the time integrated TTC below 1.5 s (evaluation.SURROGATE_METRICS), in all and with the vehicle at speed
TIT_SAFETY, TIT_AT_SPEED = "tit", "tit_at_speed"
# the readings every safety claim is judged under beside the paper's count (claims_report.claims_table)
SAFETY_READINGS = {
    AT_SPEED_SAFETY: "events at speed",
    TIT_SAFETY: "TIT",
    TIT_AT_SPEED: "TIT at speed",
}
# the unit of a result that is an absolute per-run difference: where the reference's mean is 0 (in too
# many resamples) a relative gain is undefined, and the difference in the metric's own unit is reported
ABSOLUTE = " per run"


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


def _absolute(candidate: torch.Tensor, reference: torch.Tensor, metric: str, indices: torch.Tensor) -> dict:
    """The paired per-run difference in the metric's unit (positive: the candidate better) and its CI."""
    sign = 1.0 if metric in HIGHER_IS_BETTER else -1.0
    difference = sign * (candidate - reference)
    low, high = percentile_interval(difference[indices].mean(-1))
    return {"ours": float(difference.mean()), "low": low, "high": high, "unit": ABSOLUTE}


def evaluate_claim(claim: Claim, points: Points) -> dict:
    """Our number for ``claim`` with its 95 % paired-bootstrap CI, from the experiment's points.

    A gain is relative (``unit`` "%"); where the reference method's mean is 0 (in the sample or
    in too many resamples: a relative gain is undefined) it is the paired per-run difference in
    the metric's own unit instead (``unit`` :data:`ABSOLUTE`, positive = the candidate better).
    """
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
        best, best_absolute = None, None
        for x in [claim.x] if claim.kind == "at" else xs:
            c, r, agents = paired(points, x, claim.method, claim.versus, claim.metric)
            if not len(c):
                continue
            idx = resample_indices(agents, RESAMPLES, generator)
            estimate, samples = gain_samples(c, r, claim.metric, idx)
            low, high = percentile_interval(samples)
            if not (torch.isfinite(estimate) and math.isfinite(low) and math.isfinite(high)):
                # no relative gain where the reference mean is 0: the absolute difference instead
                found = {**_absolute(c, r, claim.metric, idx), "n": len(c), "where": x}
                if best_absolute is None or found["ours"] > best_absolute["ours"]:
                    best_absolute = found
                continue
            if best is None or float(estimate) > best["ours"]:
                best = {"ours": float(estimate), "low": low, "high": high, "n": len(c), "unit": "%", "where": x}
        return best or best_absolute or {"ours": None}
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
        estimate = torch.stack(estimates).mean()
        low, high = percentile_interval(torch.stack(resamples).mean(0))
        where = "mean of " + ", ".join(f"{x:g}" for x in xs)
        if not (torch.isfinite(estimate) and math.isfinite(low) and math.isfinite(high)):
            # a point with a reference mean of 0: the mean of the points' absolute differences
            candidate = torch.stack([c for c, _, _ in pairs]).mean(0)
            reference = torch.stack([r for _, r, _ in pairs]).mean(0)
            return {**_absolute(candidate, reference, claim.metric, idx), "n": n, "where": where}
        return {"ours": float(estimate), "low": low, "high": high, "n": n, "unit": "%", "where": where}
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
    if result.get("unit") == ABSOLUTE and claim.kind != "direction":
        return _judge_absolute(claim, result)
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


def _judge_absolute(claim: Claim, result: dict) -> Verdict:
    """A gain claim judged on an absolute difference: its direction only (a % of 0 is no number to hold)."""
    V = VerdictClass
    low, high = result["low"], result["high"]
    claimed = claim.sign if claim.paper is None else (1 if claim.paper > 0 else -1 if claim.paper < 0 else 0)
    if low == high == 0.0:
        return Verdict(V.NOT_REPRODUCED, ABSOLUTE_NONE)
    if (low > 0 and claimed > 0) or (high < 0 and claimed < 0):
        return Verdict(V.PARTLY, ABSOLUTE_DIRECTION)
    if (high < 0 and claimed > 0) or (low > 0 and claimed < 0):
        return Verdict(V.CONTRADICTED, ABSOLUTE_DETAIL)
    return Verdict(V.INCONCLUSIVE, ABSOLUTE_DETAIL)


def verdict(claim: Claim, result: dict) -> str:
    """The text of :func:`judge`'s verdict (kept for callers that compare sentences)."""
    return judge(claim, result).text


def on_metric(claim: Claim, metric: str) -> Claim | None:
    """The same safety claim judged on another safety metric (e.g. a key of :data:`SAFETY_READINGS`).

    None for a claim on another metric than the paper's near-collision count.
    """
    return dataclasses.replace(claim, metric=metric) if claim.metric == SAFETY else None


def at_speed(claim: Claim) -> Claim | None:
    """The same safety claim counted in events at speed only (None for a claim on another metric)."""
    return on_metric(claim, AT_SPEED_SAFETY)
