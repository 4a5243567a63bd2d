"""How many agents and paired runs a gain needs: variance components, power, the cheapest design.

A point's paired gain comes from ``A`` agent pairs (one trained agent per method; the sweeps
deal run ``i`` to pair ``i mod A``) with ``R`` paired runs each (a traffic seed shared by both
methods). Its spread has two parts: **between agents** ``σ_b²`` (one pair's mean gain about
the point's: training seeds differ; more runs per agent cannot average it away) and **within
agents** ``σ_w²`` (one paired run's gain about its pair's: traffic seeds, and the agents'
response to them; the traffic common to both methods cancels in the pair).

:func:`gain_components` estimates both on the claim's relative scale, in (% of the reference
mean)², by the delta method: the ratio estimate ``ĝ = sign · (c̄ / r̄ - 1)`` moves, to first
order, with the mean of ``ψ_j = 100 · sign · (c_j - ρ̂ r_j) / r̄`` (``ρ̂ = c̄ / r̄``), so the
components of ``ψ`` (:func:`anova_components`: a one-way random-effects ANOVA by agent pair,
method of moments, ``σ_b²`` truncated at 0) are those of the gain. With a handful of agents
``σ_b²`` is rough.

:func:`design_power` is the power of the two-sided test of "no gain" that holds its size
whatever ``σ_b²``: the t-test on the ``A`` pair means (``A - 1`` degrees of freedom; the
estimate's variance is ``σ_b²/A + σ_w²/(A R)``), the noncentral t's tail integrated over the
chi-square numerically (no SciPy). :func:`required_design` is the cheapest design reaching a
power. ``tests/reproduction/test_power.py`` runs designs on synthetic two-level data and finds
the formula's power. The harness's verdicts use the two-level percentile bootstrap, close to
this test but not it: with five agents its size came out near 3 % where the agents do not
differ and near 6 % at ``σ_b² = σ_w² / 9`` (400 simulated draws each).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Hashable, Sequence
from statistics import NormalDist

import numpy as np

__all__ = [
    "Components",
    "Design",
    "anova_components",
    "design_power",
    "gain_components",
    "required_design",
    "required_runs",
    "t_critical",
]

_GRID = 2001  # points of the quadrature over log chi-square
_erfc = np.frompyfunc(math.erfc, 1, 1)


@dataclasses.dataclass(frozen=True)
class Components:
    """Variance components of a paired gain, in the gain's squared unit ((% of the reference mean)²).

    Examples:
        >>> Components(between=4.0, within=12.0).within
        12.0
    """

    between: float  # σ_b²: between agent pairs
    within: float  # σ_w²: between paired runs (traffic seeds) of one agent pair


@dataclasses.dataclass(frozen=True)
class Design:
    """``agents`` agent pairs (one agent per method each), ``runs_per_agent`` paired runs each, its power.

    Examples:
        >>> Design(10, 4, 0.8).runs
        40
    """

    agents: int
    runs_per_agent: int
    power: float

    @property
    def runs(self) -> int:
        """Paired runs per point."""
        return self.agents * self.runs_per_agent


def anova_components(values: Sequence[float] | np.ndarray, groups: Sequence[Hashable]) -> Components:
    """One-way random-effects ANOVA (method of moments) of ``values`` grouped by ``groups``.

    Args:
        values: one value per run.
        groups: per run, its group's label (here: its agent pair).

    ``within = MSW``, ``between = max(0, (MSB - MSW) / n₀)`` with ``n₀ = (N - Σ nₐ² / N) / (k - 1)``.

    Examples:
        >>> c = anova_components([1.0, 3.0, 5.0, 7.0], ["a", "a", "b", "b"])
        >>> c.between, c.within
        (7.0, 2.0)
    """
    if len(values) != len(groups):
        raise ValueError(f"values and groups must have one entry per run, got {len(values)} and {len(groups)}")
    members: dict[Hashable, list[float]] = {}
    for value, group in zip(values, groups, strict=True):
        members.setdefault(group, []).append(float(value))
    k, n = len(members), len(values)
    if k < 2 or n <= k:
        raise ValueError(f"values need at least 2 groups and a group with 2 runs, got {k} groups of {n} runs")
    grand = sum(map(float, values)) / n
    means = {g: sum(v) / len(v) for g, v in members.items()}
    msb = sum(len(v) * (means[g] - grand) ** 2 for g, v in members.items()) / (k - 1)
    msw = sum((x - means[g]) ** 2 for g, v in members.items() for x in v) / (n - k)
    n0 = (n - sum(len(v) ** 2 for v in members.values()) / n) / (k - 1)
    return Components(between=max(0.0, (msb - msw) / n0), within=msw)


def gain_components(
    candidate: Sequence[float] | np.ndarray,
    reference: Sequence[float] | np.ndarray,
    agents: Sequence[Hashable],
    *,
    higher_is_better: bool,
) -> tuple[float, Components]:
    """The paired relative gain in % (positive: candidate better) and its components (delta method).

    Args:
        candidate: per paired run, the candidate's value.
        reference: per paired run, the reference's value (the gain is in % of its mean).
        agents: per paired run, its agent pair (``bootstrap.agent_of``).
        higher_is_better: the metric's direction.

    Examples:
        >>> gain, c = gain_components([90.0, 80.0, 70.0, 60.0], [100.0] * 4, "aabb", higher_is_better=False)
        >>> round(gain, 6), round(c.between, 6), round(c.within, 6)
        (25.0, 175.0, 50.0)
    """
    c, r = np.asarray(candidate, dtype=float), np.asarray(reference, dtype=float)
    if c.shape != r.shape or c.ndim != 1:
        raise ValueError(f"candidate and reference must be paired 1-d samples, got {c.shape} and {r.shape}")
    if r.mean() == 0:
        raise ValueError("reference must have a nonzero mean (a relative gain is undefined), got mean 0")
    sign = 1.0 if higher_is_better else -1.0
    ratio = c.mean() / r.mean()
    influence = 100.0 * sign * (c - ratio * r) / r.mean()
    return float(100.0 * sign * (ratio - 1.0)), anova_components(influence.tolist(), list(agents))


@functools.lru_cache(maxsize=4096)
def _chi_grid(df: int) -> tuple[np.ndarray, np.ndarray]:
    """sqrt(V / df) for V ~ chi²(df) on a grid in log V, with the quadrature weights."""
    x = np.linspace(min(math.log(df) - 10.0, -80.0 / df), math.log(df + 20.0 * math.sqrt(2.0 * df) + 40.0), _GRID)
    log_density = 0.5 * df * (x - math.log(2.0)) - 0.5 * np.exp(x) - math.lgamma(0.5 * df)
    return np.sqrt(np.exp(x) / df), np.exp(log_density) * (x[1] - x[0])


def _two_sided_tail(c: float, df: int, ncp: float) -> float:
    """P(|T| > c) for T noncentral t with ``df`` degrees of freedom and noncentrality ``ncp``."""
    s, w = _chi_grid(df)
    rt2 = math.sqrt(2.0)
    upper = 0.5 * np.asarray(_erfc((c * s - ncp) / rt2), dtype=float)
    lower = 0.5 * np.asarray(_erfc((c * s + ncp) / rt2), dtype=float)
    return float(np.sum(w * (upper + lower)))


def _check_share(name: str, value: float) -> None:
    if not 0.0 < value < 1.0:
        raise ValueError(f"{name} must be in (0, 1), got {value}")


@functools.lru_cache(maxsize=4096)
def t_critical(df: int, confidence: float = 0.95) -> float:
    """The two-sided critical value of Student's t (Newton's method from the normal quantile).

    Examples:
        >>> round(t_critical(1), 3), round(t_critical(4), 3)
        (12.706, 2.776)
    """
    _check_share("confidence", confidence)
    if df < 1:
        raise ValueError(f"df must be at least 1, got {df}")
    alpha, (s, w) = 1.0 - confidence, _chi_grid(df)
    c = NormalDist().inv_cdf(1.0 - alpha / 2)  # below the root: the tail is convex there, Newton climbs to it
    for _ in range(100):
        density = float(np.sum(w * 2.0 * s * np.exp(-0.5 * (c * s) ** 2))) / math.sqrt(2.0 * math.pi)
        step = (_two_sided_tail(c, df, 0.0) - alpha) / density
        c += step
        if abs(step) < 1e-10 * c:
            break
    return c


def _check_design(effect: float, components: Components, agents: int, name: str = "agents") -> None:
    if not (math.isfinite(effect) and effect != 0):
        raise ValueError(f"effect must be a finite nonzero gain, got {effect}")
    if not (components.between >= 0 and components.within >= 0):
        raise ValueError(f"components must be >= 0, got {components}")
    if agents < 2:
        raise ValueError(f"{name} must be at least 2 (the test has agents - 1 degrees of freedom), got {agents}")


def design_power(
    effect: float, components: Components, agents: int, runs_per_agent: float, *, confidence: float = 0.95
) -> float:
    """The power of the two-sided t-test on agent-pair means to find a gain ``effect``.

    Args:
        effect: the true gain, in the components' unit (e.g. % of the reference mean).
        components: ``σ_b²`` and ``σ_w²`` (:func:`gain_components`).
        agents: agent pairs ``A`` (at least 2).
        runs_per_agent: paired runs per agent pair ``R`` (``math.inf``: the limit of many runs).
        confidence: the test's confidence (its size is ``1 - confidence``).

    Examples:
        >>> round(design_power(5.0, Components(10.0, 100.0), agents=8, runs_per_agent=10), 3)
        0.774
    """
    _check_design(effect, components, agents)
    _check_share("confidence", confidence)
    if not runs_per_agent >= 1:
        raise ValueError(f"runs_per_agent must be at least 1, got {runs_per_agent}")
    variance = components.between / agents + components.within / (agents * runs_per_agent)
    if variance == 0:
        return 1.0
    return _two_sided_tail(t_critical(agents - 1, confidence), agents - 1, abs(effect) / math.sqrt(variance))


def required_runs(
    effect: float,
    components: Components,
    agents: int,
    *,
    power: float = 0.8,
    confidence: float = 0.95,
    max_runs: int = 100_000,
) -> int | None:
    """The fewest paired runs per agent pair reaching ``power`` with ``agents`` pairs (None: not within ``max_runs``).

    Args:
        effect: the true gain, in the components' unit.
        components: ``σ_b²`` and ``σ_w²``.
        agents: agent pairs.
        power: the power to reach, in (0, 1).
        confidence: the test's confidence.
        max_runs: the most runs per agent pair tried.

    Examples:
        >>> required_runs(5.0, Components(10.0, 100.0), agents=8)
        12
    """
    _check_share("power", power)
    _check_design(effect, components, agents)
    normal, bound = NormalDist(), abs(effect) / math.sqrt(components.between / agents or 1e-300)
    z = normal.inv_cdf(0.5 + confidence / 2)  # a z-test with as many runs as one likes beats the t-test:
    if normal.cdf(bound - z) + normal.cdf(-bound - z) < power:  # no R reaches the power (quick to rule out)
        return None
    if design_power(effect, components, agents, max_runs, confidence=confidence) < power:
        return None
    low, high = 0, max_runs  # power(low) < power <= power(high); power grows with the runs
    while high - low > 1:
        mid = (low + high) // 2
        if mid >= 1 and design_power(effect, components, agents, mid, confidence=confidence) >= power:
            high = mid
        else:
            low = mid
    return high


def required_design(
    effect: float,
    components: Components,
    *,
    power: float = 0.8,
    confidence: float = 0.95,
    agent_cost: float = 1.0,
    run_cost: float = 0.0,
    max_agents: int = 1000,
    max_runs: int = 100_000,
) -> Design | None:
    """The cheapest design (``agent_cost · A + run_cost · A · R``) reaching ``power``; None if none within the limits.

    Args:
        effect: the true gain, in the components' unit.
        components: ``σ_b²`` and ``σ_w²``.
        power: the power to reach, in (0, 1).
        confidence: the test's confidence.
        agent_cost: the cost of one agent pair (its trainings).
        run_cost: the cost of one paired run.
        max_agents: the most agent pairs tried.
        max_runs: the most runs per agent pair tried.

    The default costs give the fewest agents, then the fewest runs. Ties: fewer runs.

    Examples:
        >>> design = required_design(5.0, Components(10.0, 100.0), agent_cost=1.0, run_cost=0.1)
        >>> design.agents, design.runs_per_agent, round(design.power, 3)
        (10, 7, 0.814)
    """
    _check_share("power", power)
    _check_design(effect, components, max_agents, "max_agents")
    if agent_cost < 0 or run_cost < 0 or agent_cost + run_cost == 0:
        raise ValueError(f"agent_cost and run_cost must be >= 0, not both 0, got {agent_cost} and {run_cost}")
    best, best_cost = None, math.inf
    for agents in range(2, max_agents + 1):
        if agent_cost * agents > best_cost:
            break
        runs = required_runs(effect, components, agents, power=power, confidence=confidence, max_runs=max_runs)
        if runs is None:
            continue
        cost = agent_cost * agents + run_cost * agents * runs
        if cost < best_cost or (cost == best_cost and best is not None and agents * runs < best.runs):
            achieved = design_power(effect, components, agents, runs, confidence=confidence)
            best, best_cost = Design(agents, runs, achieved), cost
    return best
