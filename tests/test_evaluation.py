"""The reproduction harness end to end on a tiny grid: real SUMO, real worker processes."""
from __future__ import annotations

import csv
import json
import math
import os
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "recipes"))

import evaluate  # noqa: E402
import report  # noqa: E402
from saint_acc import Config as TrainConfig, train  # noqa: E402

from saint_torchrl.evaluation import METRICS, make_policy  # noqa: E402
from saint_torchrl.measures import onsets  # noqa: E402
from saint_torchrl.statistics import paired_gains, relative_gain, summarize  # noqa: E402
from saint_torchrl.sweeps import RunSpec, load_results  # noqa: E402

TINY = dict(experiments=("penetration_on", "latency"), methods=("base", "saint"), penetration_rates=(0.2, 0.8),
            runs=2, workers=2, episode_length=20.0, spacetime=True, progress=False)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Tiny trained runs, named as recipes/saint_acc.py names them by default."""
    root = tmp_path_factory.mktemp("checkpoints")
    train(TrainConfig(method="saint", out_dir=str(root / "saint-onramp-s0"), total_frames=40, episode_length=20.0,
                      warmup_frames=16, checkpoint_frames=40, logger="none", progress=False))
    return root


def lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_tiny_grid_end_to_end_with_resume(checkpoints, tmp_path):
    cfg = evaluate.Config(checkpoint_dir=str(checkpoints), out_dir=str(tmp_path / "out"), **TINY)
    evaluate.main(cfg)
    out = Path(cfg.out_dir)
    results = out / "results.jsonl"
    # Base has no equipped vehicles: one run per seed serves both penetration rates
    # (2 base + 4 saint + 2 latency runs of saint)
    rows = [json.loads(line) for line in lines(results)]
    assert len(rows) == 8 and len({r["run_id"] for r in rows}) == 8
    assert {r["method"] for r in rows} == {"base", "saint"}
    assert {r["seed"] for r in rows} == {10_000, 10_001}  # paired: the same seeds for every method
    assert os.getpid() not in {r["pid"] for r in rows}  # ran in worker processes
    for row in rows:
        assert all(key in row for key in METRICS)
        assert row["mean_speed"] > 0 and row["throughput"] >= 0
    assert sum("latencies_ms" in r for r in rows) == 2

    with (out / "summary.csv").open() as handle:
        summary = list(csv.DictReader(handle))
    assert {"estimate", "ci_low", "ci_high", "n"} <= set(summary[0])
    speed = [r for r in summary if r["metric"] == "mean_speed" and r["experiment"] == "penetration_on"]
    assert len(speed) == 4  # 2 points x 2 methods
    for r in speed:
        assert int(r["n"]) == 2 and float(r["ci_low"]) <= float(r["estimate"]) <= float(r["ci_high"])
    with (out / "gains.csv").open() as handle:
        gains = list(csv.DictReader(handle))
    assert {g["versus"] for g in gains if g["experiment"] == "penetration_on"} == {"base"}
    assert {"gain_pct", "gain_pct_ci_low", "gain_pct_ci_high", "difference_ci_low"} <= set(gains[0])
    for name in ("fig_penetration_on_safety", "fig_penetration_on_efficiency", "fig_latency_cdf", "fig_spacetime"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG", name

    # rerunning skips every finished run
    before = results.read_text()
    evaluate.main(cfg)
    assert results.read_text() == before
    # an interrupted sweep: two runs lost, a half-written line left behind
    kept = lines(results)[:-2]
    results.write_text("\n".join(kept) + '\n{"run_id": "trunc')
    evaluate.main(cfg)
    finished = load_results(results)
    assert len(finished) == 8 and set(finished) == {r["run_id"] for r in rows}
    assert len(lines(results)) == 6 + 1 + 2  # kept, the partial line, the two reruns


@pytest.mark.parametrize("change, message", [
    (dict(penetration_rates=(0.0, 0.5)), "penetration_rate"),
    (dict(ttc_thresholds=(4.0, 12.0), experiments=("motivation",), methods=("all",)), "ttc_threshold"),
    (dict(experiments=("penetration_of",)), "experiments"),
    (dict(methods=("saint", "sant")), "methods"),
    (dict(runs=0), "runs"),
    (dict(decision_intervals=(1.0, 0.25), experiments=("interval",), methods=("saint",)), "decision_interval"),
])
def test_bad_grids_fail_before_any_simulation(checkpoints, tmp_path, change, message):
    cfg = evaluate.Config(checkpoint_dir=str(checkpoints), out_dir=str(tmp_path / "out"), **{**TINY, **change})
    with pytest.raises(ValueError, match=message):
        evaluate.main(cfg)
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_missing_checkpoint_fails_fast_and_keeps_results(checkpoints, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text('{"run_id": "kept"}\n')
    cfg = evaluate.Config(checkpoint_dir=str(checkpoints), out_dir=str(out),
                          **{**TINY, "experiments": ("penetration_off",)})
    with pytest.raises(FileNotFoundError, match="saint_acc.py --method"):
        evaluate.main(cfg)
    assert (out / "results.jsonl").read_text() == '{"run_id": "kept"}\n'


def test_run_identity(checkpoints, tmp_path):
    saint = str(checkpoints / "saint-onramp-s0" / "policy.pt")
    spec = dict(experiment="e", scenario="onramp", x=0.0, run=0, seed=1)
    base = [RunSpec.make(method="base", penetration_rate=rate, **spec) for rate in (0.05, 0.8)]
    assert base[0].run_id == base[1].run_id and base[0].penetration_rate == 0.0
    assert RunSpec.make(method="saint", checkpoint=saint, **spec).run_id != \
        RunSpec.make(method="saint", checkpoint=saint, **{**spec, "seed": 2}).run_id
    copy = tmp_path / "policy.pt"
    state = torch.load(saint, weights_only=False)
    state["frames"] += 1  # a different agent under another path
    torch.save(state, copy)
    assert RunSpec.make(method="saint", checkpoint=saint, **spec).run_id != \
        RunSpec.make(method="saint", checkpoint=str(copy), **spec).run_id
    with pytest.raises(ValueError, match="zhu checkpoint"):
        make_policy("zhu", saint)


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
        return [{"seed": i, "near_collision_events": v, "mean_speed": 30 - v, "method": method}
                for i, v in enumerate(values)]
    points = {(0.5, "saint"): rows([1, 2, 3, 2], "saint"), (0.5, "zhu"): rows([4, 4, 5, 3], "zhu")}
    gains = {g["metric"]: g for g in paired_gains(points, ["near_collision_events", "mean_speed"])}
    safety = gains["near_collision_events"]
    assert safety["versus"] == "zhu" and safety["difference"] == pytest.approx(2.0)
    assert safety["gain_pct"] == pytest.approx(50.0) and safety["probability_of_improvement"] == 1.0
    assert gains["mean_speed"]["gain_pct"] > 0  # faster is better
    summary = summarize(points, ["mean_speed"])
    assert [s["n"] for s in summary] == [4, 4]
    assert all(s["ci_low"] <= s["estimate"] <= s["ci_high"] for s in summary)


def test_near_collision_events_count_rises_across_intervals():
    first = torch.tensor([[1, 0, 1], [1, 0, 0], [0, 1, 1]], dtype=torch.bool)  # [K=3 sub-steps, 3 slots]
    assert onsets(first).sum() == 4  # slot 0 once, slot 1 once, slot 2 twice
    second = torch.tensor([[1, 1, 0], [1, 0, 0]], dtype=torch.bool)
    # slots 1 and 2 were flagged at the end of the first interval: slot 1 goes on, slot 0 rises
    assert onsets(second, first[-1]).tolist() == [[True, False, False], [False, False, False]]


def test_report_verdicts():
    claim = report.Claim("x", "penetration_on", "near_collision_events", "at", 40.0, x=0.8)
    result = {"ours": 50.0, "n": 20}
    assert report.verdict(claim, {**result, "low": 30.0, "high": 60.0}) == "reproduced"
    assert report.verdict(claim, {**result, "low": -5.0, "high": 60.0}).startswith("inconclusive")
    assert report.verdict(claim, {**result, "low": 45.0, "high": 60.0}) == "partly (direction; ours larger)"
    assert report.verdict(claim, {**result, "low": -5.0, "high": 20.0}).startswith("not reproduced")
    assert report.verdict(claim, {**result, "low": -50.0, "high": -20.0}) == "contradicted"
    assert report.verdict(claim, {**result, "low": math.nan, "high": math.nan}).startswith("undefined")
    assert report.verdict(claim, {**result, "n": 3, "low": 30.0, "high": 60.0}).startswith("too few")
    assert report.verdict(claim, {"ours": None}) == "no runs"
    marginal = report.Claim("m", "interval", "mean_speed", "direction", x=1.0, x_other=3.0, sign=0)
    assert report.verdict(marginal, {**result, "low": -0.5, "high": 0.5}) == "reproduced"
    assert report.verdict(marginal, {**result, "low": -0.5, "high": 1.5}) == "inconclusive"
    assert report.verdict(marginal, {**result, "low": 1.2, "high": 1.5}) == "not reproduced"


def test_report_claims_on_paired_rows():
    def rows(method, values):
        return [{"seed": i, "near_collision_events": v, "mean_speed": 20.0 + v, "method": method}
                for i, v in enumerate(values)]
    points = {(0.4, "saint"): rows("saint", [5, 5, 5, 5, 5]), (0.4, "zhu"): rows("zhu", [10, 10, 10, 10, 10]),
              (0.8, "saint"): rows("saint", [0, 0, 0, 0, 0]), (0.8, "zhu"): rows("zhu", [0, 0, 0, 0, 0])}
    up_to = report.evaluate_claim(report.Claim("u", "e", "near_collision_events", "max", 50.0), points)
    assert up_to["ours"] == pytest.approx(50.0) and up_to["where"] == 0.4  # 0.8 has no relative gain
    mean = report.evaluate_claim(report.Claim("m", "e", "near_collision_events", "mean", 50.0), points)
    assert math.isnan(mean["ours"])  # one point undefined: so is the average
    assert report.evaluate_claim(report.Claim("n", "e", "mean_speed", "mean", 1.0), {})["ours"] is None
