"""Relative and paired gains, summaries: the statistics on crafted rows (no SUMO)."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.reproduction.bootstrap import paired_gains, relative_gain, summarize


def test_relative_gain_and_paired_signs():
    reference = torch.tensor([10.0, 20.0, 30.0, 40.0], dtype=torch.float64)
    gain, low, high = relative_gain(reference * 0.5, reference, higher_is_better=False)
    assert gain == pytest.approx(50.0) and low == pytest.approx(50.0) and high == pytest.approx(50.0)
    gain, low, high = relative_gain(reference * 1.2, reference, higher_is_better=True)
    assert gain == pytest.approx(20.0)
    noisy = reference + torch.tensor([3.0, -3.0, 1.0, -1.0], dtype=torch.float64)
    gain, low, high = relative_gain(noisy, reference, higher_is_better=True)
    assert low < gain < high

    def rows(values, method):
        return [
            {"seed": i, "near_collision_events": v, "mean_speed": 30 - v, "method": method}
            for i, v in enumerate(values)
        ]

    points = {(0.5, "saint"): rows([1, 2, 3, 2], "saint"), (0.5, "zhu"): rows([4, 4, 5, 3], "zhu")}
    gains = {g["metric"]: g for g in paired_gains(points, ["near_collision_events", "mean_speed"])}
    safety = gains["near_collision_events"]
    assert safety["versus"] == "zhu" and safety["difference"] == pytest.approx(2.0)
    assert safety["gain_pct"] == pytest.approx(50.0) and safety["probability_of_improvement"] == 1.0
    assert gains["mean_speed"]["gain_pct"] > 0  # faster is better
    summary = summarize(points, ["mean_speed"])
    assert [s["n"] for s in summary] == [4, 4]
    assert all(s["ci_low"] <= s["estimate"] <= s["ci_high"] for s in summary)


def test_one_agent_resamples_runs_exactly_as_the_plain_bootstrap():
    from saint_torchrl.reproduction.bootstrap import resample_indices

    plain = torch.randint(7, (50, 7), generator=torch.Generator().manual_seed(3))
    same = resample_indices([("sha",)] * 7, 50, torch.Generator().manual_seed(3))
    assert torch.equal(plain, same)


def test_several_agents_resample_agents_then_their_runs():
    from saint_torchrl.reproduction.bootstrap import mean_interval, resample_indices

    # two trained agents, one much better than the other: 20 runs each, dealt round-robin
    agents = ["a", "b"] * 20
    values = torch.tensor([0.0, 10.0] * 20, dtype=torch.float64) + torch.arange(40) * 0.01
    idx = resample_indices(agents, 2000, torch.Generator().manual_seed(0))
    assert idx.shape == (2000, 40)
    drawn = [{agents[i] for i in row.tolist()} for row in idx]
    assert all(len(d) in (1, 2) for d in drawn)
    assert sum(d == {"a"} for d in drawn) > 300  # both draws the same agent: about a quarter
    for row in idx[:20].tolist():  # position j belongs to the (j mod 2)-th drawn agent
        assert agents[row[0]] == agents[row[2]] == agents[row[4]] == agents[row[6]]
    mean, low, high = mean_interval(values, agents)
    plain_mean, plain_low, plain_high = mean_interval(values, ["one"] * 40)
    assert mean == pytest.approx(plain_mean)
    assert low < 1.0 and high > 9.0  # agent-to-agent variation: either agent alone is plausible
    assert plain_low > 3.0 and plain_high < 7.0  # traffic variation only


def test_runs_of_a_point_are_dealt_over_the_trained_agents():
    from saint_torchrl.reproduction import SweepPlan
    from saint_torchrl.reproduction.experiments import Experiment

    experiment = Experiment("pr", "onramp", "penetration_rate", (0.2,), ("zhu",))
    specs = experiment.run_specs(
        5, {"zhu": ["docs/results/zhu-onramp-s0-policy.pt", "docs/results/zhu-offramp-s0-policy.pt"]}
    )
    assert [s.checkpoint for s in specs] == [
        "docs/results/zhu-onramp-s0-policy.pt",
        "docs/results/zhu-offramp-s0-policy.pt",
    ] * 2 + ["docs/results/zhu-onramp-s0-policy.pt"]
    assert len({s.seed for s in specs}) == 5  # each run its own traffic, the same for every method
    assert SweepPlan(checkpoint_seed=3).training_seeds() == (3,)
    assert SweepPlan(checkpoint_seeds=(0, 1, 2)).training_seeds() == (0, 1, 2)
    with pytest.raises(ValueError, match="checkpoint_seeds must be distinct"):
        SweepPlan(checkpoint_seeds=(1, 1)).training_seeds()
