"""The run manifest: what a training run and a sweep record to be redone elsewhere, and the SUMO check on resume."""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys

import pytest

from saint_torchrl import manifest
from saint_torchrl.manifest import (
    ROW_KEY,
    check_sumo_versions,
    environment,
    git_state,
    read_manifest,
    run_manifest,
    sumo_version,
    write_manifest,
)


@pytest.fixture(autouse=True)
def manifest_logs(monkeypatch):
    """The module's logger enabled: an in-process ``lint-imports`` (tests/test_layout.py) disables existing loggers."""
    monkeypatch.setattr(logging.getLogger("saint_torchrl.manifest"), "disabled", False)


def test_the_environment_names_every_version_a_reader_needs():
    setup = environment()
    assert setup["package"] == {"name": "saint-torchrl", "version": "0.1.0"}
    assert setup["sumo"]["version"] == sumo_version() != "unknown"
    assert {"eclipse-sumo", "libsumo", "traci"} <= set(setup["sumo"])
    assert sumo_version() in setup["sumo"]["sumo --version"]  # the binary the package runs agrees here
    assert {"torch", "torchrl", "tensordict"} <= {k for k, v in setup["libraries"].items() if v}
    assert re.fullmatch(r"\d+\.\d+\.\d+", setup["python"])
    git = setup["git"]
    assert re.fullmatch(r"[0-9a-f]{40}", git["commit"]) and isinstance(git["dirty"], bool)


def test_no_git_and_no_checkout_say_so(monkeypatch, tmp_path):
    monkeypatch.setattr(manifest.shutil, "which", lambda name: None)
    assert git_state.__wrapped__() == {
        "commit": None,
        "dirty": None,
        "note": "git not found: the package version is the reference",
    }
    monkeypatch.undo()
    monkeypatch.setattr(manifest, "_PACKAGE_ROOT", tmp_path)
    assert git_state.__wrapped__()["note"] == "not a git checkout (an installed package)"


def test_versions_are_read_once_per_process(monkeypatch):
    first = environment()
    sumo_version()

    def no_subprocess(*args, **kwargs):
        raise AssertionError("a version read again")

    monkeypatch.setattr(manifest.subprocess, "run", no_subprocess)
    monkeypatch.setattr(manifest.importlib.metadata, "version", no_subprocess)
    assert environment() == first and sumo_version() == first["sumo"]["version"]


def test_the_manifest_module_loads_no_torch():
    code = (
        "import sys\nfrom saint_torchrl.manifest import run_manifest\nrun_manifest('sweep', {'first_seed': 1})\n"
        "print(sorted(m for m in ('torch', 'torchrl', 'tensordict') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_run_on_another_setup_keeps_the_earlier_one(tmp_path):
    path = tmp_path / "manifest.json"
    first = write_manifest(path, run_manifest("training", {"seed": 0}))
    again = write_manifest(path, run_manifest("training", {"seed": 0}))  # same machine: written over
    assert "earlier" not in again
    moved = run_manifest("training", {"seed": 0})
    moved["sumo"] = {**moved["sumo"], "version": "1.20.0"}
    written = write_manifest(path, moved)
    assert [entry["sumo"] for entry in written["earlier"]] == [first["sumo"]]
    assert read_manifest(path) == json.loads(json.dumps(written))


def test_rows_of_another_sumo_are_flagged_naming_both_versions(caplog):
    caplog.set_level(logging.INFO, logger="saint_torchrl.manifest")
    rows = [{ROW_KEY: "1.20.0"}, {ROW_KEY: "1.28.0"}]
    check_sumo_versions(rows, source="a.jsonl", manifest=None, current="1.28.0")
    [warning] = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert "SUMO 1.20.0 (1 rows)" in warning.getMessage() and "this sweep runs SUMO 1.28.0" in warning.getMessage()
    caplog.clear()
    check_sumo_versions([{ROW_KEY: "1.28.0"}], source="b.jsonl", manifest=None, current="1.28.0")
    assert not caplog.records  # the same version: nothing to say


def test_unversioned_rows_are_noted_once_unless_a_manifest_records_a_version(caplog):
    caplog.set_level(logging.INFO, logger="saint_torchrl.manifest")
    old = [{"run_id": "a"}, {"run_id": "b"}]
    for _ in range(2):
        check_sumo_versions(old, source="old.jsonl", manifest=None, current="1.28.0")
    assert [(r.levelno, "2 rows record no SUMO version" in r.getMessage()) for r in caplog.records] == [
        (logging.INFO, True)
    ]
    caplog.clear()
    versioned = {"sumo": {"version": "1.28.0"}, "rows_without_version": 2}
    check_sumo_versions(old, source="old.jsonl", manifest=versioned, current="1.28.0")
    assert not caplog.records  # the two rows its first manifest accepted
    check_sumo_versions([*old, {"run_id": "c"}], source="old.jsonl", manifest=versioned, current="1.28.0")
    [warning] = caplog.records
    assert warning.levelno == logging.WARNING and "SUMO unknown (1 rows)" in warning.getMessage()
    caplog.clear()
    check_sumo_versions([], source="new.jsonl", manifest={"sumo": {"version": "1.20.0"}}, current="1.28.0")
    assert "SUMO 1.20.0 (its manifest)" in caplog.records[0].getMessage()


def short_specs(runs):
    from saint_torchrl.reproduction import RunSpec

    return [
        RunSpec.make(
            experiment="e", method="base", scenario="onramp", x=0.0, run=run, seed=20_000 + run, episode_length=10.0
        )
        for run in runs
    ]


def test_a_sweep_records_its_manifest_and_flags_a_resume_on_another_sumo(tmp_path, caplog):
    from saint_torchrl.reproduction import run_sweep
    from saint_torchrl.reproduction.results_file import manifest_path

    results = tmp_path / "results.jsonl"
    rows = run_sweep(short_specs([0]), results, workers=1, manifest={"config": {"first_seed": 20_000}})
    [row] = rows.values()
    assert row[ROW_KEY] == sumo_version()
    written = read_manifest(manifest_path(results))
    assert written["kind"] == "sweep" and written["sumo"]["version"] == sumo_version()
    assert written["seeds"] == {"first_seed": 20_000, "traffic_seeds": [20_000]}
    assert written["git"] == git_state() and written["results"] == "results.jsonl"
    # the file as another SUMO left it: its row and its manifest say 1.20.0
    results.write_text(json.dumps({**row, ROW_KEY: "1.20.0"}) + "\n")
    manifest_path(results).write_text(json.dumps({**written, "sumo": {**written["sumo"], "version": "1.20.0"}}))
    caplog.set_level(logging.WARNING, logger="saint_torchrl.manifest")
    run_sweep(short_specs([0, 1]), results, workers=1)
    [warning] = [record for record in caplog.records if record.name == "saint_torchrl.manifest"]
    assert "SUMO 1.20.0 (1 rows)" in warning.getMessage()
    assert f"this sweep runs SUMO {sumo_version()}" in warning.getMessage()
    resumed = read_manifest(manifest_path(results))
    assert [entry["sumo"]["version"] for entry in resumed["earlier"]] == ["1.20.0"]


@pytest.fixture
def offline_wandb(monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb-config"))


def test_a_training_run_records_its_manifest_everywhere(tmp_path, offline_wandb):
    import torch

    from saint_torchrl.method import train
    from saint_torchrl.method.training_configs import TrainConfig

    out = tmp_path / "run"
    cfg = TrainConfig(
        method="zhu", seed=7, total_frames=20, episode_length=10.0, warmup_frames=8, progress=False, out_dir=str(out)
    )
    summary = train(cfg)
    written = read_manifest(out / "manifest.json")
    assert written["kind"] == "training" and written["seeds"] == {
        "seed": 7,
        "torch_seed": 7,
        "worker_env_seeds": [7],
    }
    for setting in ("ttc_reading", "efficiency", "driver", "acc_vehicle", "step_length", "alpha", "beta"):
        assert written["config"][setting] == json.loads(json.dumps(getattr(cfg, setting)))
    assert summary["manifest"] == written
    assert json.loads((out / "summary.json").read_text())["manifest"] == written
    for name in ("checkpoint.pt", "policy.pt"):
        assert torch.load(out / name, weights_only=True)["manifest"] == written
    [hparams] = (out / "csv").rglob("hparams*.txt")
    assert json.dumps(written) in hparams.read_text()
