"""Variance components, the power of a two-level design and the cheapest design (no SUMO, no torch)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saint_torchrl.reproduction.power_analysis import (
    Components,
    anova_components,
    design_power,
    gain_components,
    required_design,
    required_runs,
    t_critical,
)


def two_level(rng, effect: float, parts: Components, sizes) -> tuple[np.ndarray, list[int]]:
    """One synthetic experiment: ``effect + u[a] + e[a, j]`` for the runs of each group, and their groups."""
    u = rng.normal(0.0, math.sqrt(parts.between), len(sizes))
    values = [effect + u[a] + rng.normal(0.0, math.sqrt(parts.within), n) for a, n in enumerate(sizes)]
    return np.concatenate(values), [a for a, n in enumerate(sizes) for _ in range(n)]


def simulated_power(effect: float, parts: Components, agents: int, runs: int, simulations: int, seed: int) -> float:
    """The share of synthetic experiments in which the t-test on agent means rejects "no gain" (two-sided, 95 %)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, math.sqrt(parts.between), (simulations, agents, 1))
    e = rng.normal(0.0, math.sqrt(parts.within), (simulations, agents, runs))
    means = (effect + u + e).mean(axis=2)
    t = means.mean(axis=1) / (means.std(axis=1, ddof=1) / math.sqrt(agents))
    return float(np.mean(np.abs(t) > t_critical(agents - 1)))


def test_the_components_recover_known_values_over_many_draws():
    rng, truth = np.random.default_rng(0), Components(between=4.0, within=9.0)
    sizes = [4, 6, 8, 10, 12] * 4  # 20 groups, unbalanced
    estimates = [anova_components(*two_level(rng, 3.0, truth, sizes)) for _ in range(400)]
    assert np.mean([c.between for c in estimates]) == pytest.approx(truth.between, rel=0.08)
    assert np.mean([c.within for c in estimates]) == pytest.approx(truth.within, rel=0.02)


def test_no_spread_between_groups_is_a_between_component_of_zero_not_below():
    values, groups = two_level(np.random.default_rng(1), 0.0, Components(0.0, 1.0), [3] * 5)
    assert anova_components(values.tolist(), groups).between >= 0.0


def test_gain_components_are_on_the_relative_scale_and_the_shared_traffic_cancels():
    """Counts whose traffic factor (40 % spread, shared by both methods) is far larger than the agents' effects."""
    rng, agents, runs, gain = np.random.default_rng(2), 10, 20, 10.0
    gains, between, within = [], [], []
    for _ in range(200):
        traffic = 1000.0 * (1.0 + 0.4 * rng.standard_normal((agents, runs)))
        u = rng.normal(0.0, 0.03, (agents, 1))  # 3 % of the reference mean between agent pairs
        e = rng.normal(0.0, 0.05, (agents, runs))  # 5 % between paired runs of one pair
        reference = traffic
        candidate = traffic * (1.0 - gain / 100.0) - 1000.0 * (u + e)  # fewer is better: u > 0 helps the candidate
        labels = [a for a in range(agents) for _ in range(runs)]
        ours, parts = gain_components(candidate.ravel(), reference.ravel(), labels, higher_is_better=False)
        gains.append(ours)
        between.append(parts.between)
        within.append(parts.within)
    assert np.mean(between) == pytest.approx(3.0**2, rel=0.15)
    assert np.mean(within) == pytest.approx(5.0**2, rel=0.1)
    assert np.mean(gains) == pytest.approx(gain, abs=0.3)  # the gain's spread is the design's, as planned:
    assert np.std(gains) == pytest.approx(math.sqrt(3.0**2 / agents + 5.0**2 / (agents * runs)), rel=0.15)


def test_the_sign_follows_the_metric_direction():
    candidate, reference = [11.0, 12.0, 13.0, 12.0], [10.0] * 4
    assert gain_components(candidate, reference, "aabb", higher_is_better=True)[0] == pytest.approx(20.0)
    assert gain_components(candidate, reference, "aabb", higher_is_better=False)[0] == pytest.approx(-20.0)


@pytest.mark.parametrize(("df", "confidence", "table"), [(1, 0.95, 12.7062), (2, 0.95, 4.3027), (5, 0.95, 2.5706),
                                                         (30, 0.95, 2.0423), (10, 0.99, 3.1693)])  # fmt: skip
def test_the_critical_values_are_students(df, confidence, table):
    assert t_critical(df, confidence) == pytest.approx(table, abs=1e-4)


@pytest.mark.parametrize(
    ("effect", "parts", "agents", "runs"),
    [
        (0.0, Components(10.0, 100.0), 5, 8),  # no effect: the test's size, 5 %
        (5.0, Components(10.0, 100.0), 8, 10),
        (3.0, Components(0.0, 30.0), 2, 20),  # one degree of freedom
        (10.0, Components(50.0, 5.0), 3, 2),  # mostly between agents
        (2.0, Components(1.0, 200.0), 20, 5),
    ],
)
def test_the_power_formula_matches_the_simulated_power(effect, parts, agents, runs):
    simulated = simulated_power(effect, parts, agents, runs, simulations=40_000, seed=agents)
    formula = 0.05 if effect == 0 else design_power(effect, parts, agents, runs)
    assert simulated == pytest.approx(formula, abs=0.012)  # 40,000 draws: a standard error of 0.0025 at most


def test_the_required_design_reaches_the_power_and_one_run_less_does_not():
    parts = Components(10.0, 100.0)
    design = required_design(5.0, parts, agent_cost=1.0, run_cost=0.1)
    assert design is not None and design.power >= 0.8
    assert design_power(5.0, parts, design.agents, design.runs_per_agent - 1) < 0.8
    assert required_runs(5.0, parts, design.agents) == design.runs_per_agent
    assert simulated_power(5.0, parts, design.agents, design.runs_per_agent, 20_000, seed=3) >= 0.78


def cost(design) -> float:
    return design.agents + 0.05 * design.runs


def test_the_design_shrinks_as_the_effect_grows():
    parts = Components(20.0, 400.0)
    designs = [required_design(effect, parts, agent_cost=1.0, run_cost=0.05) for effect in (3.0, 6.0, 12.0)]
    assert all(d is not None for d in designs)
    costs = [cost(d) for d in designs if d is not None]
    assert costs == sorted(costs, reverse=True) and costs[0] > costs[-1]
    assert [d.runs for d in designs if d is not None] == sorted(
        (d.runs for d in designs if d is not None), reverse=True
    )


def test_the_design_shrinks_as_the_between_agent_variance_falls():
    designs = [required_design(4.0, Components(b, 400.0), agent_cost=1.0, run_cost=0.05) for b in (40.0, 10.0, 0.0)]
    assert all(d is not None for d in designs)
    agents = [d.agents for d in designs if d is not None]
    assert agents == sorted(agents, reverse=True) and agents[0] > agents[-1]
    costs = [cost(d) for d in designs if d is not None]
    assert costs == sorted(costs, reverse=True) and costs[0] > costs[-1]


def test_an_effect_no_number_of_agents_can_reach_is_no_design():
    assert required_design(1.0, Components(1000.0, 1.0), max_agents=50) is None
    assert required_runs(1.0, Components(1000.0, 1.0), agents=10) is None


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: design_power(5.0, Components(1.0, 1.0), agents=1, runs_per_agent=10), r"agents must be at least 2"),
        (lambda: design_power(0.0, Components(1.0, 1.0), agents=5, runs_per_agent=10), r"effect must be .*nonzero"),
        (lambda: design_power(5.0, Components(1.0, 1.0), agents=5, runs_per_agent=0), r"runs_per_agent must be"),
        (lambda: design_power(5.0, Components(-1.0, 1.0), agents=5, runs_per_agent=3), r"components must be >= 0"),
        (lambda: required_design(0.0, Components(1.0, 1.0)), r"effect must be .*nonzero"),
        (lambda: required_design(5.0, Components(1.0, 1.0), max_agents=1), r"max_agents must be at least 2"),
        (lambda: required_design(5.0, Components(1.0, 1.0), power=1.0), r"power must be in \(0, 1\), got 1.0"),
        (lambda: required_runs(5.0, Components(1.0, 1.0), 5, power=0.0), r"power must be in \(0, 1\), got 0.0"),
        (lambda: required_runs(5.0, Components(1.0, 1.0), 5, power=1.5), r"power must be in \(0, 1\), got 1.5"),
        (lambda: design_power(5.0, Components(1.0, 1.0), 5, 3, confidence=95), r"confidence must be in \(0, 1\)"),
        (lambda: anova_components([1.0, 2.0, 3.0], ["a", "a", "a"]), r"at least 2 groups"),
        (lambda: gain_components([1.0, 2.0], [0.0, 0.0], "ab", higher_is_better=False), r"reference must have"),
    ],
)
def test_bad_input_is_one_line_naming_the_parameter(call, message):
    with pytest.raises(ValueError, match=message) as error:
        call()
    assert "\n" not in str(error.value)
