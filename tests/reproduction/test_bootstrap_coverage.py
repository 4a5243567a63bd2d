"""The bootstrap intervals are as wide as their confidence says, and cover a known mean as often.

Synthetic runs with a known mean: every trained agent shifts its runs by its own effect
(drawn once per agent), every run adds its traffic noise. The width tests are fast and
catch a mislabelled confidence (a 90 % interval called 95 %); the coverage tests draw many
samples and are slow.
"""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.reproduction.bootstrap import mean_interval

MEAN = 10.0


def synthetic_runs(agents: int, runs_each: int, agent_sd: float, run_sd: float, generator: torch.Generator):
    """Values of ``agents * runs_each`` runs, dealt round-robin over the agents as the sweeps deal them."""
    labels = [i % agents for i in range(agents * runs_each)]
    effect = torch.randn(agents, generator=generator, dtype=torch.float64) * agent_sd
    noise = torch.randn(len(labels), generator=generator, dtype=torch.float64) * run_sd
    return MEAN + effect[torch.tensor(labels)] + noise, labels


def test_one_agent_interval_is_the_normal_95_percent_width():
    values = MEAN + torch.randn(2000, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    mean, low, high = mean_interval(values, ["one"] * len(values))
    standard_error = values.std() / len(values) ** 0.5
    # 1.96 standard errors each side for 95 %; a 90 % interval would be 1.64, a 99 % one 2.58
    assert (high - low) / 2 / standard_error == pytest.approx(1.96, abs=0.1)
    assert low < mean < high


def test_two_level_interval_is_as_wide_as_the_agents_spread():
    generator = torch.Generator().manual_seed(2)
    values, labels = synthetic_runs(agents=400, runs_each=2, agent_sd=1.0, run_sd=0.5, generator=generator)
    mean, low, high = mean_interval(values, labels)
    agent_means = torch.stack([values[torch.tensor(labels) == a].mean() for a in range(400)])
    standard_error = agent_means.std() / 400**0.5  # the agents, not the 800 runs, are the sample
    assert (high - low) / 2 / standard_error == pytest.approx(1.96, abs=0.12)


def coverage(agents: int, runs_each: int, agent_sd: float, trials: int) -> float:
    generator = torch.Generator().manual_seed(agents * 1000 + runs_each)
    covered = 0
    for trial in range(trials):
        values, labels = synthetic_runs(agents, runs_each, agent_sd, 1.0, generator)
        _, low, high = mean_interval(values, labels, seed=trial)
        covered += low <= MEAN <= high
    return covered / trials


@pytest.mark.slow
@pytest.mark.parametrize(
    "agents, runs_each, agent_sd, expected",
    [
        (20, 4, 1.0, (0.93, 0.97)),  # enough agents: about nominal
        (1, 40, 0.0, (0.93, 0.97)),  # one agent, the plain bootstrap over runs
        # the sweeps' design, five agents of eight runs each: the percentile interval over five
        # agents is too narrow when agents differ as much as runs do (measured 0.88), and too
        # wide when they do not differ at all (0.98); REPRODUCTION.md says so
        (5, 8, 1.0, (0.84, 0.92)),
        (5, 8, 0.0, (0.96, 1.0)),
    ],
)
def test_the_interval_covers_a_known_mean(agents, runs_each, agent_sd, expected):
    low, high = expected
    assert low <= coverage(agents, runs_each, agent_sd, trials=1000) <= high
