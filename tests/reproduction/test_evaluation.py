"""The reproduction harness end to end on a tiny grid: real SUMO, real worker processes."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest
import torch

from saint_torchrl.method import TrainConfig, train
from saint_torchrl.reproduction import (
    METRICS,
    SEVERITY_METRICS,
    SURROGATE_METRICS,
    RunSpec,
    SweepPlan,
    build_specs,
    load_results,
    make_policy,
)
from saint_torchrl.reproduction.pipeline import run_plan

TINY = dict(
    experiments=("penetration_on", "latency"),
    methods=("all",),  # a named experiment runs every method asked for: latency has no Base
    trained_ablation=False,
    penetration_rates=(0.2, 0.8),
    runs=2,
    workers=2,
    episode_length=20.0,
    spacetime=True,
    progress=False,
)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Tiny trained runs, named as training names them by default."""
    root = tmp_path_factory.mktemp("checkpoints")
    for method in ("saint", "zhu"):
        train(
            TrainConfig(
                method=method,
                out_dir=str(root / f"{method}-onramp-s0"),
                total_frames=40,
                episode_length=20.0,
                warmup_frames=16,
                checkpoint_frames=40,
                logger="none",
                progress=False,
            )
        )
    return root


def lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_tiny_grid_end_to_end_with_resume(checkpoints, tmp_path):
    cfg = SweepPlan(checkpoint_dir=str(checkpoints), out_dir=str(tmp_path / "out"), **TINY)
    run_plan(cfg)
    out = Path(cfg.out_dir)
    results = out / "results.jsonl"
    # Base has no equipped vehicles: one run per seed serves both penetration rates
    # (2 base + 4 each of zhu, saint and ablation + 2 latency runs each of zhu and saint)
    rows = [json.loads(line) for line in lines(results)]
    assert len(rows) == 18 and len({r["run_id"] for r in rows}) == 18
    assert {r["method"] for r in rows} == {"base", "zhu", "saint", "ablation"}
    assert {r["seed"] for r in rows} == {10_000, 10_001}  # paired: the same seeds for every method
    assert os.getpid() not in {r["pid"] for r in rows}  # ran in worker processes
    for row in rows:
        assert all(key in row for key in (*METRICS, *SEVERITY_METRICS, *SURROGATE_METRICS))
        for metric in SURROGATE_METRICS:  # each at-speed measure splits like the events, both ways
            by_speed = row[f"{metric}_at_speed"] + row[f"{metric}_creep"]
            by_who = sum(row[f"{metric}_{g}"] for g in ("equipped_mainline", "equipped_non_mainline"))
            by_who += sum(row[f"{metric}_{g}"] for g in ("human_mainline", "human_non_mainline"))
            assert by_speed == pytest.approx(row[metric]) and by_who == pytest.approx(row[metric]), metric
        assert 0 <= row["pet_conflicts"] <= row["pet_events"] and row["tit"] <= 1.5 * row["tet"]
        assert row["mean_speed"] > 0 and row["throughput"] >= 0
        events = row["near_collision_events"]
        speed_split = row["near_collision_events_at_speed"] + row["near_collision_events_creep"]
        who_split = sum(row[f"near_collision_events_{g}"] for g in ("equipped_mainline", "equipped_non_mainline"))
        who_split += sum(row[f"near_collision_events_{g}"] for g in ("human_mainline", "human_non_mainline"))
        assert speed_split == who_split == events
        if row["method"] == "base":  # no equipped vehicle on the road
            assert (
                row["near_collision_events_equipped_mainline"]
                == row["near_collision_events_equipped_non_mainline"]
                == 0
            )
    assert sum(r["near_collision_events"] for r in rows) > 0  # the split was tried on real events
    for metric in ("tet", "drac_events", "hard_braking_events", "pet_events"):  # and the measures on real traffic
        assert sum(r[metric] for r in rows) > 0, metric
    assert sum("latencies_ms" in r for r in rows) == 4

    with (out / "summary.csv").open() as handle:
        summary = list(csv.DictReader(handle))
    assert {"estimate", "ci_low", "ci_high", "n"} <= set(summary[0])
    speed = [r for r in summary if r["metric"] == "mean_speed" and r["experiment"] == "penetration_on"]
    assert len(speed) == 8  # 2 points x 4 methods
    for r in speed:
        assert int(r["n"]) == 2 and float(r["ci_low"]) <= float(r["estimate"]) <= float(r["ci_high"])
    with (out / "gains.csv").open() as handle:
        gains = list(csv.DictReader(handle))
    assert {g["versus"] for g in gains if g["experiment"] == "penetration_on"} == {"base", "zhu", "ablation"}
    assert {"gain_pct", "gain_pct_ci_low", "gain_pct_ci_high", "difference_ci_low"} <= set(gains[0])
    for name in ("fig_penetration_on_safety", "fig_penetration_on_efficiency", "fig_latency_cdf", "fig_spacetime"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG", name

    # rerunning skips every finished run
    before = results.read_text()
    run_plan(cfg)
    assert results.read_text() == before
    # an interrupted sweep: two runs lost, a half-written line left behind
    kept = lines(results)[:-2]
    results.write_text("\n".join(kept) + '\n{"run_id": "trunc')
    run_plan(cfg)
    finished = load_results(results)
    assert len(finished) == 18 and set(finished) == {r["run_id"] for r in rows}
    assert len(lines(results)) == 16 + 1 + 2  # kept, the partial line, the two reruns


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(penetration_rates=(0.0, 0.5)), "penetration_rate"),
        (dict(ttc_thresholds=(4.0, 12.0), experiments=("motivation",), methods=("all",)), "ttc_threshold"),
        (dict(experiments=("penetration_of",)), "experiments"),
        (dict(methods=("saint", "sant")), "methods"),
        (dict(runs=0), "runs"),
        (dict(decision_intervals=(1.0, 0.25), experiments=("interval",), methods=("saint",)), "decision_interval"),
    ],
)
def test_bad_grids_fail_before_any_simulation(checkpoints, tmp_path, change, message):
    cfg = SweepPlan(checkpoint_dir=str(checkpoints), out_dir=str(tmp_path / "out"), **{**TINY, **change})
    with pytest.raises(ValueError, match=message):
        run_plan(cfg)
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_missing_checkpoint_fails_fast_and_keeps_results(checkpoints, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text('{"run_id": "kept"}\n')
    cfg = SweepPlan(checkpoint_dir=str(checkpoints), out_dir=str(out), **{**TINY, "experiments": ("penetration_off",)})
    with pytest.raises(FileNotFoundError, match="saint_acc.py --method"):
        run_plan(cfg)
    assert (out / "results.jsonl").read_text() == '{"run_id": "kept"}\n'


def test_run_identity(checkpoints, tmp_path):
    saint = str(checkpoints / "saint-onramp-s0" / "policy.pt")
    spec = dict(experiment="e", scenario="onramp", x=0.0, run=0, seed=1)
    base = [RunSpec.make(method="base", penetration_rate=rate, **spec) for rate in (0.05, 0.8)]
    assert base[0].run_id == base[1].run_id and base[0].penetration_rate == 0.0
    assert (
        RunSpec.make(method="saint", checkpoint=saint, **spec).run_id
        != RunSpec.make(method="saint", checkpoint=saint, **{**spec, "seed": 2}).run_id
    )
    copy = tmp_path / "policy.pt"
    state = torch.load(saint, weights_only=False)
    state["frames"] += 1  # a different agent under another path
    torch.save(state, copy)
    assert (
        RunSpec.make(method="saint", checkpoint=saint, **spec).run_id
        != RunSpec.make(method="saint", checkpoint=str(copy), **spec).run_id
    )
    with pytest.raises(ValueError, match="zhu checkpoint"):
        make_policy("zhu", saint)


def test_optional_experiments_run_only_when_named():
    from saint_torchrl.reproduction.experiments import EXPERIMENT_NAMES

    assert SweepPlan().selected() == list(EXPERIMENT_NAMES)  # "all" is the paper's
    assert SweepPlan(experiments=("all", "algorithms")).selected() == [*EXPERIMENT_NAMES, "algorithms"]
    assert SweepPlan(experiments=("algorithms",)).selected() == ["algorithms"]
    with pytest.raises(ValueError, match="algorithms"):
        SweepPlan(experiments=("algorithm",)).selected()
    with pytest.raises(ValueError, match="backend must be one of"):
        build_specs(SweepPlan(experiments=("latency",), backend="dask"))


def test_two_sweeps_cannot_share_a_results_file(tmp_path):
    """A second sweep (here a real process holding the lock) gets a clear error; nothing is written."""
    import subprocess
    import sys

    from saint_torchrl.reproduction import run_sweep

    results = tmp_path / "results.jsonl"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pathlib import Path; "
            "from saint_torchrl.reproduction.results_file import exclusive_results\n"
            f"with exclusive_results(Path({str(results)!r})):\n    print('locked', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        spec = RunSpec.make(experiment="e", method="base", scenario="onramp", x=0.0, run=0, seed=1, episode_length=5.0)
        with pytest.raises(RuntimeError, match="another sweep is writing"):
            run_sweep([spec], results, workers=1)
        assert not results.exists()
    finally:
        holder.kill()
        holder.wait()
    assert len(run_sweep([spec], results, workers=1)) == 1  # the holder is gone: so is its lock


@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_that_fails_twice_is_named_and_the_sweep_goes_on(checkpoints, tmp_path, workers):
    """The policy file vanishes after validation: its runs fail (retried once), the others finish."""
    import shutil

    from saint_torchrl.reproduction import run_sweep
    from saint_torchrl.reproduction.results_file import failures_path

    vanishing = tmp_path / "policy.pt"
    shutil.copy(checkpoints / "saint-onramp-s0" / "policy.pt", vanishing)
    common = dict(experiment="e", scenario="onramp", x=0.2, penetration_rate=0.2, episode_length=5.0)
    specs = [
        RunSpec.make(method="saint", run=0, seed=1, checkpoint=str(vanishing), **common),
        *(RunSpec.make(method="base", run=i, seed=1 + i, **common) for i in range(2)),
    ]

    def progress(**_):  # called once the specs are validated, before any run: the file goes
        vanishing.unlink()
        return None

    results = tmp_path / "results.jsonl"
    rows = run_sweep(specs, results, workers=workers, progress=progress)
    assert {row["method"] for row in rows.values()} == {"base"} and len(rows) == 2
    failed = [json.loads(line) for line in failures_path(results).read_text().splitlines()]
    assert [f["run_id"] for f in failed] == [specs[0].run_id] and "FileNotFoundError" in failed[0]["error"]
    assert len(load_results(results)) == 2  # no partial row for the failed run


def test_the_driver_is_part_of_a_run_and_v1_runs_keep_their_recorded_ids():
    # the first row of docs/reproduction/results.jsonl, recorded before the driver was a setting
    settings = dict(experiment="penetration_on", method="base", scenario="onramp", x=0.8, run=0, seed=10000)
    assert RunSpec.make(**settings, driver="v1").run_id == "78a0be31d0cc527b"
    assert RunSpec.make(**settings).driver == "paper-regime"
    assert RunSpec.make(**settings).run_id != "78a0be31d0cc527b"  # another driver is another run
    with pytest.raises(ValueError, match="driver preset must be one of"):
        RunSpec.make(**settings, driver="v2")
    assert SweepPlan.from_dict({"runs": 2}).driver == "v1"  # a sweep saved before the setting
    assert SweepPlan().driver == "paper-regime"
