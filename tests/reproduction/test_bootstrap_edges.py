"""The bootstrap's tables row by row: their columns, order, seeds and agents, and the cells' edges (no SUMO).

Written against the mutants that outlived tests/reproduction/test_bootstrap.py (`.ci/mutation`).
"""

from __future__ import annotations

import math

import pytest
import torch

from saint_torchrl.reproduction.bootstrap import (
    GAIN_COLUMNS,
    MIN_RUNS_FOR_CI,
    RESAMPLES,
    SUMMARY_COLUMNS,
    agent_of,
    estimate_cell,
    gain_cell,
    mean_interval,
    paired_gains,
    percentile_interval,
    relative_gain,
    resample_indices,
    summarize,
)

NAN = float("nan")


def generator(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def test_cells_show_a_ci_from_the_minimum_run_count_and_say_when_either_end_is_undefined():
    assert estimate_cell(2.0, 1.0, 3.0, MIN_RUNS_FOR_CI, 1) == "2.0 [1.0, 3.0]"
    assert gain_cell(2.0, 1.0, 3.0, MIN_RUNS_FOR_CI) == "+2.0 % [+1.0, +3.0]"
    for low, high in [(NAN, 3.0), (1.0, NAN)]:
        assert estimate_cell(2.0, low, high, 10, 1) == "2.0 [CI undefined]"
        assert gain_cell(2.0, low, high, 10) == "+2.0 % [CI undefined]"


def test_a_runs_agent_is_its_checkpoint_digest():
    assert agent_of({"checkpoint_sha": "a1"}, {"checkpoint_sha": "b2"}) == ("a1", "b2")
    assert agent_of({}) == (None,)  # a method with no trained agent


def test_resampling_is_reproducible_from_its_generator():
    for agents in (["a"] * 6, ["a", "b", "c"] * 2):
        first, second = resample_indices(agents, 50, generator(4)), resample_indices(agents, 50, generator(4))
        assert torch.equal(first, second)
        assert not torch.equal(first, resample_indices(agents, 50, generator(5)))


def test_agents_need_no_order_among_themselves():
    # a run without a checkpoint digest beside runs with one: (None,) and ("sha",) do not compare
    idx = resample_indices([(None,), ("sha",)] * 3, 20, generator())
    assert idx.shape == (20, 6)


def test_every_position_draws_a_run_of_its_own_drawn_agent_and_any_of_its_runs():
    agents = ["a", "b", "c"] * 10  # position j belongs to the (j mod 3)-th drawn agent
    idx = resample_indices(agents, 2000, generator())
    for row in idx[:50].tolist():
        for first in range(3):
            assert len({agents[i] for i in row[first::3]}) == 1
    assert len(set(idx[:, 0].tolist())) > 3  # not one run per agent: any of its ten


def test_percentile_interval_cuts_each_tail_of_its_confidence():
    samples = torch.arange(1001, dtype=torch.float64) / 1000  # 0, 0.001, ..., 1
    assert percentile_interval(samples) == pytest.approx((0.025, 0.975))
    assert percentile_interval(samples, 0.5) == pytest.approx((0.25, 0.75))


def test_relative_gain_over_a_reference_mean_of_one():
    gain, low, high = relative_gain(torch.tensor([2.0, 2.0]), torch.tensor([1.0, 1.0]), higher_is_better=True)
    assert (gain, low, high) == (100.0, 100.0, 100.0)


def test_relative_gain_refuses_unpaired_or_batched_samples():
    with pytest.raises(
        ValueError, match=r"must be paired 1-d samples, got torch.Size\(\[3\]\) and torch.Size\(\[4\]\)"
    ):
        relative_gain(torch.ones(3), torch.ones(4), higher_is_better=True)
    with pytest.raises(ValueError, match="must be paired 1-d samples"):
        relative_gain(torch.ones(2, 3), torch.ones(2, 3), higher_is_better=True)


def agent_effect(n: int = 20):
    """Paired runs of two agents (alternating) far apart, the reference alike for both."""
    candidate = torch.tensor([10.0, 20.0] * (n // 2), dtype=torch.float64) + torch.arange(n) * 0.01
    reference = torch.full((n,), 15.0, dtype=torch.float64) + torch.arange(n) * 0.02
    return candidate, reference, ["a", "b"] * (n // 2)


def test_relative_gain_is_reproducible_and_its_interval_follows_confidence_and_agents():
    candidate, reference, agents = agent_effect()
    once = relative_gain(candidate, reference, higher_is_better=True, generator=generator(1))
    assert once == relative_gain(candidate, reference, higher_is_better=True, generator=generator(1))
    narrow = relative_gain(candidate, reference, higher_is_better=True, generator=generator(1), confidence=0.5)
    assert once[1] < narrow[1] < narrow[2] < once[2]
    two_level = relative_gain(candidate, reference, higher_is_better=True, generator=generator(1), agents=agents)
    assert two_level[2] - two_level[1] > 2 * (once[2] - once[1])  # either agent alone is plausible


def test_mean_interval_is_reproducible_from_its_seed_and_the_plain_bootstrap_with_one_agent():
    values = torch.rand(20, dtype=torch.float64, generator=generator(5))
    one = ["a"] * 20
    assert mean_interval(values, one) == mean_interval(values, one, 0) != mean_interval(values, one, 1)
    plain = percentile_interval(values[resample_indices(one, RESAMPLES, generator(0))].mean(-1))
    assert mean_interval(values, one)[1:] == pytest.approx(plain, rel=1e-6)  # resample for resample
    _, _, agents = agent_effect()
    assert mean_interval(values, agents) == mean_interval(values, agents, 0) != mean_interval(values, agents, 1)


def rows(method: str, values, shas=None, seeds=None, metric: str = "near_collision_events") -> list[dict]:
    seeds = range(len(values)) if seeds is None else seeds
    out = [{"seed": s, metric: v, "mean_speed": 30.0 - v, "method": method} for s, v in zip(seeds, values)]
    for row, sha in zip(out, shas or []):
        row["checkpoint_sha"] = sha
    return out


def test_summary_rows_have_the_summary_columns_in_x_then_method_order():
    points = {
        (0.5, "zhu"): rows("zhu", [4.0, 5.0]),
        (0.2, "saint"): rows("saint", [1.0, 2.0, 4.0]),
        (0.3, "saint"): [],  # no finished run: no row, and the points after it still get theirs
        (0.2, "zhu"): rows("zhu", [3.0]),
        (0.5, "saint"): rows("saint", [2.0, 2.0]),
    }
    summary = summarize(points, ["near_collision_events"])
    assert [(s["x"], s["method"]) for s in summary] == [(0.2, "saint"), (0.2, "zhu"), (0.5, "saint"), (0.5, "zhu")]
    assert all(tuple(s) == SUMMARY_COLUMNS for s in summary)
    assert summary[0]["experiment"] == "" and summary[0]["metric"] == "near_collision_events"
    assert summary[0]["sd"] == pytest.approx(float(torch.tensor([1.0, 2.0, 4.0]).std()))
    assert summary[1]["sd"] == 0.0  # one run: no spread
    assert summary[2]["sd"] == 0.0 and summary[3]["sd"] == pytest.approx(math.sqrt(0.5))
    assert summarize(points, ["near_collision_events"], seed=0) == summary


def test_summaries_follow_their_seed_and_two_level_ones_keep_float64():
    # (TorchRL's bootstrap_estimate, the one-agent path, computes in the default dtype, float32)
    noisy = {(0.2, "saint"): rows("saint", [1.0 + 1e-9, 1.0 + 3e-9, 7.0, 2.0, 5.0], ["a", "b"] * 3)}
    estimate = summarize(noisy, ["near_collision_events"])[0]["estimate"]
    assert estimate == pytest.approx((16.0 + 4e-9) / 5, abs=1e-12)
    assert summarize(noisy, ["near_collision_events"], seed=3) != summarize(noisy, ["near_collision_events"])
    assert summarize(noisy, ["near_collision_events"], seed=0) == summarize(noisy, ["near_collision_events"])


def test_paired_gains_pair_seeds_at_each_x_and_skip_what_has_no_partner():
    points = {
        (0.1, "zhu"): rows("zhu", [4.0, 4.0]),  # no saint at 0.1: nothing, and 0.2 is still compared
        (0.2, "base"): rows("base", [9.0], seeds=[7]),  # no seed in common with saint: no row
        (0.2, "saint"): rows("saint", [1.0, 2.0, 3.0]),
        (0.2, "zhu"): rows("zhu", [4.0, 4.0, 5.0, 6.0], seeds=[0, 1, 2, 3]),  # seed 3: saint did not finish it
        (0.5, "saint"): rows("saint", [1.0, 1.0]),
        (0.5, "zhu"): rows("zhu", [2.0, 2.0]),
    }
    gains = paired_gains(points, ["near_collision_events", "mean_speed"])
    assert [(g["x"], g["versus"], g["metric"]) for g in gains] == [
        (0.2, "zhu", "near_collision_events"),
        (0.2, "zhu", "mean_speed"),
        (0.5, "zhu", "near_collision_events"),
        (0.5, "zhu", "mean_speed"),
    ]
    assert all(tuple(g) == GAIN_COLUMNS for g in gains)
    assert gains[0]["n"] == 3 and gains[0]["experiment"] == "" and gains[0]["method"] == "saint"
    assert gains[0]["difference"] == pytest.approx(7.0 / 3)  # zhu - saint: fewer events is better
    assert gains[1]["difference"] == pytest.approx(7.0 / 3)  # saint - zhu: faster is better
    assert paired_gains(points, ["mean_speed"], seed=0) == paired_gains(points, ["mean_speed"])


def gain_row(points) -> dict:
    (row,) = paired_gains(points, ["near_collision_events"])
    return row


def test_a_gains_intervals_are_the_paired_bootstrap_of_one_agent_or_two_levels_of_several():
    candidate, reference, labels = agent_effect()
    saint, zhu = candidate.tolist(), reference.tolist()
    one = gain_row({(0.2, "saint"): rows("saint", saint, ["s"] * 20), (0.2, "zhu"): rows("zhu", zhu)})
    difference = reference - candidate  # fewer events is better
    assert (one["difference_ci_low"], one["difference_ci_high"]) == pytest.approx(
        mean_interval(difference, ["s"] * 20)[1:]
    )
    gain = relative_gain(candidate, reference, higher_is_better=False, generator=generator(0))
    assert (one["gain_pct"], one["gain_pct_ci_low"], one["gain_pct_ci_high"]) == pytest.approx(gain)
    for mine, theirs in [(labels, None), (["s"] * 20, labels)]:  # several saint agents, or several zhu agents
        row = gain_row({(0.2, "saint"): rows("saint", saint, mine), (0.2, "zhu"): rows("zhu", zhu, theirs)})
        agents = [agent_of(a, b) for a, b in zip(rows("s", saint, mine), rows("z", zhu, theirs))]
        assert (row["difference_ci_low"], row["difference_ci_high"]) == pytest.approx(
            mean_interval(difference, agents)[1:]
        )
        (seeded,) = paired_gains(
            {(0.2, "saint"): rows("saint", saint, mine), (0.2, "zhu"): rows("zhu", zhu, theirs)},
            ["near_collision_events"],
            seed=3,
        )
        assert (seeded["difference_ci_low"], seeded["difference_ci_high"]) == pytest.approx(
            mean_interval(difference, agents, 3)[1:]
        )
        gain = relative_gain(candidate, reference, higher_is_better=False, generator=generator(0), agents=agents)
        assert (row["gain_pct"], row["gain_pct_ci_low"], row["gain_pct_ci_high"]) == pytest.approx(gain)
        assert row["difference_ci_high"] - row["difference_ci_low"] > 2 * (
            one["difference_ci_high"] - one["difference_ci_low"]
        )
