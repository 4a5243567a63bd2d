"""Every study of ``studies/`` on a small grid: real SUMO, short episodes, its rows and its table.

Each study runs as its ``main`` does for a user (its grid over ``reproduction.studies.run_grid``
with one worker, this process: tests/reproduction/test_studies.py checks the spawned pool; its
CSV and figure written), then again with ``--plot-only``, which must print the same table from
the CSV alone: what regenerates the committed ``docs/`` pages from their committed CSVs. The
studies are imported by name from ``studies/``.
"""

from __future__ import annotations

import dataclasses
import importlib
import shutil
from pathlib import Path

import pytest

from saint_torchrl.reproduction.studies import read_rows

ROOT = Path(__file__).resolve().parents[1]
SHORT = 10.0  # s of simulated time per episode (the vehicles already there when an episode starts meet)


@pytest.fixture
def study(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "studies"))
    return importlib.import_module


def run_twice(module, cfg, capsys) -> tuple[str, list[dict]]:
    """The study's printed output and CSV rows; its ``--plot-only`` rerun prints the same."""
    module.main(cfg)
    printed = capsys.readouterr().out
    module.main(dataclasses.replace(cfg, plot_only=True))
    again = capsys.readouterr().out
    table = [line for line in printed.splitlines() if not line.startswith("wrote ")]
    assert table == [line for line in again.splitlines() if not line.startswith("wrote ")]
    csv = {"calibrate_base": "calibration.csv"}.get(module.__name__, f"{module.__name__}.csv")
    return printed, read_rows(Path(cfg.out_dir) / csv)


def test_ttc_readings(study, tmp_path, capsys):
    module = study("ttc_readings")
    cfg = module.Config(
        penetration_rates=(0.8,),
        gaps=(3.0,),
        merge_inflows=(2200.0,),
        seeds=1,
        episode_length=SHORT,
        readings=("instantaneous", "event"),
        cache_dir=str(tmp_path / "cache"),
        out_dir=str(tmp_path),
    )
    printed, rows = run_twice(module, cfg, capsys)
    assert len(rows) == 2 * 2 * 21  # (Base, ACC) x readings x the TTC* grid
    assert {(r["policy"], r["reading"]) for r in rows} == {
        (p, reading) for p in ("base", "gap3") for reading in cfg.readings
    }
    for row in rows:  # R_TTC with the paper's weights, from the counts beside it
        assert row["reward"] == -(row["fp"] + 2 * row["fn"] + 10 * row["collisions"])
    at_zero = [r for r in rows if r["ttc_threshold"] == 0.0 and r["reading"] == "instantaneous"]
    assert all(r["fp"] == 0 and r["fn"] == r["near_collision_steps"] for r in at_zero)  # TTC* = 0 warns of nothing
    assert "| Base | 2200 |" in printed and "| ACC 3 m, 80% | 2200 |" in printed
    assert len(list((tmp_path / "cache").iterdir())) == 2 and (tmp_path / "ttc_threshold_readings.png").is_file()


def test_calibrate_base(study, tmp_path, capsys):
    module = study("calibrate_base")
    cfg = module.Config(merge_inflows=(0.0, 200.0, 1800.0), seeds=1, episode_length=SHORT, workers=1)
    cfg = dataclasses.replace(cfg, out_dir=str(tmp_path))
    printed, rows = run_twice(module, cfg, capsys)
    assert [(r["inflow"], r["seed"]) for r in rows] == [(0.0, 1000), (200.0, 1000), (1800.0, 1000)]
    assert all(r["near_collision_events"] <= r["near_collisions"] for r in rows)
    assert "criteria pass" in printed and (tmp_path / "calibration.png").is_file()


def test_acc_collisions_finds_a_policy_in_its_folder_form(study, tmp_path, capsys):
    module = study("acc_collisions")
    committed = ROOT / module.Config().checkpoint_dir / "zhu-onramp-s0-policy.pt"
    (tmp_path / "agents" / "zhu-onramp-s0").mkdir(parents=True)
    shutil.copy(committed, tmp_path / "agents" / "zhu-onramp-s0" / "policy.pt")  # the run folder's form
    cfg = module.Config(
        scenarios=("onramp",),
        methods=("base", "zhu"),
        penetration_rates=(0.8,),
        presets=(module.DEFAULT_ACC,),
        gap_opening_rate=0.0,
        checkpoint_dir=str(tmp_path / "agents"),
        seeds=1,
        episode_length=SHORT,
        workers=1,
        out_dir=str(tmp_path),
    )
    printed, rows = run_twice(module, cfg, capsys)
    assert [(r["method"], r["penetration_rate"], r["acc"]) for r in rows] == [
        ("base", 0.0, ""),
        ("zhu", 0.8, module.DEFAULT_ACC),
    ]
    for row in rows:
        assert row["collisions"] == row["equipped_colliders"] + row["human_colliders"]
    assert "| onramp | Zhu | 80% |" in printed
    with pytest.raises(FileNotFoundError, match="saint_acc.py --method zhu"):
        module.main(dataclasses.replace(cfg, agent_seed=3))  # before any SUMO, saying how to train it


def test_step_length(study, tmp_path, capsys):
    module = study("step_length")
    cfg = module.Config(
        step_lengths=(0.1, 0.5),
        merge_inflows=(2200.0,),
        penetration_rates=(0.8,),
        seeds=1,
        episode_length=SHORT,
        workers=1,
        out_dir=str(tmp_path),
    )
    printed, rows = run_twice(module, cfg, capsys)
    assert [(r["step_length"], r["policy"]) for r in rows] == [
        (0.1, "Base"),
        (0.1, "ACC 80%"),
        (0.5, "Base"),
        (0.5, "ACC 80%"),
    ]
    for row in rows:
        assert row["near_events"] <= row["near_seconds"] / row["step_length"] + 1e-6  # an event lasts a sub-step
        assert 0.0 <= row["best_ttc"] <= 10.0
    assert printed.count("| 2200 |") == 4


def test_time_gap(study, tmp_path, capsys):
    module = study("time_gap")
    cfg = module.Config(
        time_gaps=(0.6,),
        gaps=(10.0,),
        penetration_rates=(0.8,),
        merge_inflows=(1200.0,),
        seeds=1,
        episode_length=SHORT,
        workers=1,
        out_dir=str(tmp_path),
    )
    printed, rows = run_twice(module, cfg, capsys)
    assert [(r["time_gap"], r["policy"]) for r in rows] == [(0.0, "Base"), (0.6, "ACC 80% gap 10 m")]
    assert "| 0.6 | ACC 80% gap 10 m | 1200 |" in printed and "| 0 | Base | 1200 |" in printed


def test_efficiency_readings(study, tmp_path, capsys):
    module = study("efficiency_readings")
    cfg = module.Config(
        gaps=(5.0, 25.0),
        penetration_rates=(0.8,),
        merge_inflows=(1200.0,),
        seeds=1,
        episode_length=SHORT,
        workers=1,
        out_dir=str(tmp_path),
    )
    printed, rows = run_twice(module, cfg, capsys)
    assert [(r["policy"], r["gap"]) for r in rows] == [("Base", 0.0), ("gap 5 m", 5.0), ("gap 25 m", 25.0)]
    assert all(0.0 <= r[f"fast_{reading}"] <= 1.0 for r in rows for reading in module.MEASURED)
    assert printed.count("| 80% | 1200 |") == 2  # one line per reading


def test_roundabout_base(study, tmp_path, capsys):
    module = study("roundabout_base")
    cfg = module.Config(entry_inflows=(200.0, 800.0), seeds=1, episode_length=SHORT, out_dir=str(tmp_path))
    printed, rows = run_twice(module, cfg, capsys)
    assert [r["entry_inflow"] for r in rows] == [200.0, 800.0]
    for row in rows:
        assert row["near_collision_events"] >= row["entry_events"] + row["ring_events"]
    assert "checks pass" in printed and (tmp_path / "roundabout_base.png").is_file()
