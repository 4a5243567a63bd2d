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
