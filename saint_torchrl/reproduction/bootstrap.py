"""Confidence intervals per grid point and paired gains, with TorchRL's bootstrap tools.

Per point, method and metric: the mean over runs with a 95 % percentile-bootstrap
interval (:func:`torchrl.collectors.bootstrap_estimate`). Per point and metric, the
paired gain of SAINT-ACC over every other method at that point, from runs on the same
traffic seeds: the mean paired difference with its interval
(:func:`torchrl.collectors.paired_comparison`) and the relative gain in % with an
interval from the same paired resampling. Gains are signed so that positive means
SAINT-ACC is better: fewer near collisions, collisions, ``|accel|``, ``|jerk|`` and latency;
higher speed and throughput; the ``difference`` column is likewise signed (other minus
SAINT-ACC for lower-is-better metrics, SAINT-ACC minus other otherwise, in the metric's
unit). The paper's "gain over Zhu" is ``(Zhu - SAINT) / Zhu``
for near collisions and ``(SAINT - Base) / Base`` for speed.

When a point's runs come from agents of several training seeds (``SweepPlan.checkpoint_seeds``),
every interval is a two-level bootstrap (:func:`resample_indices`): each resample draws
the trained agents with replacement, then runs within each drawn agent, so the intervals
hold agent-to-agent variation as well as traffic variation. With one agent it is the
plain bootstrap over runs, resample for resample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torchrl.collectors import bootstrap_estimate, paired_comparison

__all__ = [
    "LOWER_IS_BETTER",
    "HIGHER_IS_BETTER",
    "summarize",
    "paired_gains",
    "relative_gain",
    "relative_gain_samples",
    "percentile_interval",
    "mean_interval",
    "resample_indices",
    "agent_of",
    "SUMMARY_COLUMNS",
    "GAIN_COLUMNS",
    "MIN_RUNS_FOR_CI",
    "estimate_cell",
    "gain_cell",
]

LOWER_IS_BETTER = (
    "near_collisions",
    "near_collision_events",
    "collisions",
    "mean_abs_accel",
    "mean_abs_jerk",
    "decision_ms",
)
HIGHER_IS_BETTER = ("mean_speed", "throughput")
SUMMARY_COLUMNS = ("experiment", "x", "method", "metric", "n", "estimate", "ci_low", "ci_high", "sd")
GAIN_COLUMNS = (
    "experiment",
    "x",
    "metric",
    "method",
    "versus",
    "n",
    "gain_pct",
    "gain_pct_ci_low",
    "gain_pct_ci_high",
    "difference",
    "difference_ci_low",
    "difference_ci_high",
    "probability_of_improvement",
)
CONFIDENCE = 0.95
RESAMPLES = 2000
# a table's cell from fewer runs says so in place of a CI: a bootstrap of 2-4 values is no interval to go by
MIN_RUNS_FOR_CI = 5


def estimate_cell(estimate: float, low: float, high: float, n: int, digits: int) -> str:
    """A table's cell: the mean and its 95 % CI in one fixed-point notation, or the run count where too few.

    Examples:
        >>> estimate_cell(2756.4, 2620.0, 2890.2, 10, 0), estimate_cell(17.314, 16.9, 17.8, 2, 2)
        ('2756 [2620, 2890]', '17.31 (n=2, no CI)')
    """
    if n < MIN_RUNS_FOR_CI:
        return f"{estimate:.{digits}f} (n={n}, no CI)"
    if math.isnan(low) or math.isnan(high):
        return f"{estimate:.{digits}f} [CI undefined]"
    return f"{estimate:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def gain_cell(gain: float, low: float, high: float, n: int) -> str:
    """A paired relative gain in %, signed, with its CI as :func:`estimate_cell` writes one.

    Examples:
        >>> gain_cell(7.06, 1.0, 9.04, 20), gain_cell(-3.2, -9.0, 1.0, 3)
        ('+7.1 % [+1.0, +9.0]', '-3.2 % (n=3, no CI)')
    """
    if n < MIN_RUNS_FOR_CI:
        return f"{gain:+.1f} % (n={n}, no CI)"
    if math.isnan(low) or math.isnan(high):
        return f"{gain:+.1f} % [CI undefined]"
    return f"{gain:+.1f} % [{low:+.1f}, {high:+.1f}]"


def _generator(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def agent_of(*rows: dict) -> tuple:
    """The trained agents behind a run (or a pair of paired runs): their checkpoint digests."""
    return tuple(row.get("checkpoint_sha") for row in rows)


def resample_indices(
    agents: Sequence, num_resamples: int = RESAMPLES, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``[num_resamples, n]`` bootstrap indices of ``n`` runs, two-level when several agents made them.

    Args:
        agents: per run, a hashable label of the trained agent(s) behind it (:func:`agent_of`).
        num_resamples: resamples.
        generator: the resampling's generator (the intervals are reproducible).

    One agent: ``torch.randint(n, (num_resamples, n))``, the plain bootstrap over runs.
    Several (``c`` of them): each resample draws ``c`` agents with replacement and deals
    the ``n`` positions round-robin over the drawn agents, each position a run drawn with
    replacement from its agent's runs, so every agent weighs the same (the sweeps deal
    runs round-robin over agents too).

    Examples:
        >>> idx = resample_indices(["a", "a", "b", "b"], 3, torch.Generator().manual_seed(0))
        >>> idx.shape
        torch.Size([3, 4])
    """
    n = len(agents)
    labels = sorted(set(agents), key=repr)
    if len(labels) <= 1:
        return torch.randint(n, (num_resamples, n), generator=generator)
    members = [torch.tensor([i for i, a in enumerate(agents) if a == label]) for label in labels]
    sizes = torch.tensor([len(m) for m in members])
    offsets = torch.cumsum(sizes, 0) - sizes
    flat = torch.cat(members)
    drawn = torch.randint(len(labels), (num_resamples, len(labels)), generator=generator)  # agents, with replacement
    agent = drawn[:, torch.arange(n) % len(labels)]  # position j belongs to the (j mod c)-th drawn agent
    within = (torch.rand(num_resamples, n, generator=generator) * sizes[agent]).long()
    return flat[offsets[agent] + within]


def relative_gain_samples(
    candidate: torch.Tensor, reference: torch.Tensor, indices: torch.Tensor, *, higher_is_better: bool
) -> tuple[torch.Tensor, torch.Tensor]:
    """Relative gain in % (positive: candidate better), on the full sample and per resample.

    Args:
        candidate: paired samples ``[n]`` of the candidate.
        reference: paired samples ``[n]`` of the reference.
        indices: ``[num_resamples, n]`` pair indices; both sides are resampled together.
        higher_is_better: the metric's direction.

    Returns:
        (gain, per-resample gains); NaN wherever the reference mean is 0.
    """
    sign = 1.0 if higher_is_better else -1.0

    def gain(c: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        reference_mean = r.mean(-1)
        out = sign * (c.mean(-1) - reference_mean) / reference_mean * 100.0
        return torch.where(reference_mean != 0, out, torch.full_like(out, float("nan")))

    return gain(candidate, reference), gain(candidate[indices], reference[indices])


def percentile_interval(samples: torch.Tensor, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The percentile interval of bootstrap samples; NaN when more than the interval's tail
    share of them is undefined (an interval over the rest would be overconfident)."""
    alpha = (1 - confidence) / 2
    if samples.isnan().to(samples.dtype).mean() > alpha:
        return float("nan"), float("nan")
    low, high = samples.nanquantile(torch.tensor([alpha, 1 - alpha], dtype=samples.dtype))
    return float(low), float(high)


def relative_gain(
    candidate: torch.Tensor,
    reference: torch.Tensor,
    *,
    higher_is_better: bool,
    confidence: float = CONFIDENCE,
    num_resamples: int = RESAMPLES,
    generator: torch.Generator | None = None,
    agents: Sequence | None = None,
) -> tuple[float, float, float]:
    """Gain of ``candidate`` over ``reference`` in % of the reference mean, paired, with a CI.

    Pairs (run i of both) are resampled together, and the ratio of the resampled means
    is taken per resample, so the interval accounts for the reference's own spread.
    ``agents`` labels each pair's trained agents (:func:`agent_of`): several make the
    resampling two-level (:func:`resample_indices`).

    Returns:
        (gain %, low, high). The gain is NaN where the reference mean is 0 (no relative
        gain exists), and the interval is NaN when more than 2.5 % of the resamples
        have a zero reference mean (see :func:`percentile_interval`).
    """
    if candidate.shape != reference.shape or candidate.ndim != 1:
        raise ValueError(
            f"candidate and reference must be paired 1-d samples, got {candidate.shape} and {reference.shape}"
        )
    n = candidate.numel()
    indices = resample_indices([None] * n if agents is None else agents, num_resamples, generator)
    gain, samples = relative_gain_samples(candidate, reference, indices, higher_is_better=higher_is_better)
    return (float(gain), *percentile_interval(samples, confidence))


def _metric_values(rows: Sequence[dict], metric: str) -> torch.Tensor:
    return torch.tensor([float(row[metric]) for row in rows], dtype=torch.float64)


def mean_interval(values: torch.Tensor, agents: Sequence, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high) of ``values`` ([n] runs) with a 95 % bootstrap CI.

    One agent: TorchRL's :func:`~torchrl.collectors.bootstrap_estimate`. Several: the
    two-level resampling of :func:`resample_indices`, with the same percentile interval.
    """
    if len(set(agents)) <= 1:
        stats = bootstrap_estimate(
            values, statistic="mean", confidence=CONFIDENCE, num_resamples=RESAMPLES, generator=_generator(seed)
        )
        return float(stats["estimate"]), float(stats["ci_low"]), float(stats["ci_high"])
    indices = resample_indices(agents, RESAMPLES, _generator(seed))
    return (float(values.mean()), *percentile_interval(values[indices].mean(-1)))


def summarize(
    points: dict[tuple[float, str], list[dict]], metrics: Sequence[str], *, experiment: str = "", seed: int = 0
) -> list[dict]:
    """Mean and 95 % bootstrap CI per (x, method) and metric.

    Args:
        points: (x, method) -> the point's result rows (finished runs only).
        metrics: keys of the rows to summarize.
        experiment: written in every output row.
        seed: seed of the bootstrap resampling (intervals are reproducible).
    """
    out = []
    for (x, method), rows in sorted(points.items(), key=lambda item: (item[0][0], item[0][1])):
        if not rows:
            continue
        agents = [agent_of(row) for row in rows]
        for metric in metrics:
            values = _metric_values(rows, metric)
            estimate, low, high = mean_interval(values, agents, seed)
            out.append(
                {
                    "experiment": experiment,
                    "x": x,
                    "method": method,
                    "metric": metric,
                    "n": len(rows),
                    "estimate": estimate,
                    "ci_low": low,
                    "ci_high": high,
                    "sd": float(values.std()) if len(rows) > 1 else 0.0,
                }
            )
    return out


def paired_gains(
    points: dict[tuple[float, str], list[dict]],
    metrics: Sequence[str],
    *,
    method: str = "saint",
    experiment: str = "",
    seed: int = 0,
) -> list[dict]:
    """Paired gains of ``method`` over every other method at each x, on the seeds both finished.

    Rows are paired by their ``seed``; a seed finished by only one side is left out.
    """
    out = []
    xs = sorted({x for x, _ in points})
    for x in xs:
        mine = {row["seed"]: row for row in points.get((x, method), [])}
        if not mine:
            continue
        for (other_x, versus), rows in sorted(points.items(), key=lambda item: item[0][1]):
            if other_x != x or versus == method:
                continue
            theirs = {row["seed"]: row for row in rows}
            seeds = sorted(set(mine) & set(theirs))
            if not seeds:
                continue
            agents = [agent_of(mine[s], theirs[s]) for s in seeds]
            for metric in metrics:
                higher = metric in HIGHER_IS_BETTER
                candidate = _metric_values([mine[s] for s in seeds], metric)
                reference = _metric_values([theirs[s] for s in seeds], metric)
                better, worse = (candidate, reference) if higher else (reference, candidate)
                difference = paired_comparison(
                    better,
                    worse,
                    statistic="mean",
                    confidence=CONFIDENCE,
                    num_resamples=RESAMPLES,
                    generator=_generator(seed),
                )
                if len(set(agents)) > 1:  # several trained agents: the interval resamples them too
                    _, diff_low, diff_high = mean_interval(better - worse, agents, seed)
                    difference["ci_low"], difference["ci_high"] = torch.tensor(diff_low), torch.tensor(diff_high)
                gain, low, high = relative_gain(
                    candidate, reference, higher_is_better=higher, generator=_generator(seed), agents=agents
                )
                out.append(
                    {
                        "experiment": experiment,
                        "x": x,
                        "metric": metric,
                        "method": method,
                        "versus": versus,
                        "n": len(seeds),
                        "gain_pct": gain,
                        "gain_pct_ci_low": low,
                        "gain_pct_ci_high": high,
                        "difference": float(difference["estimate"]),
                        "difference_ci_low": float(difference["ci_low"]),
                        "difference_ci_high": float(difference["ci_high"]),
                        "probability_of_improvement": float(difference["probability_of_improvement"]),
                    }
                )
    return out
