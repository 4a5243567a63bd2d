"""The studies' shared plumbing: episodes in spawned worker processes, rows in a CSV and back."""

from __future__ import annotations

import csv
import dataclasses
import math
import operator
import os

import pytest

from saint_torchrl.reproduction.studies import check_study, read_rows, run_grid, run_in_processes, write_rows


def test_results_come_back_in_order_from_other_processes():
    assert run_in_processes(operator.add, [(1, 2), (3, 4), (5, 6)], workers=2) == [3, 7, 11]
    pids = run_in_processes(os.getpid, [()] * 4, workers=2)  # really other processes
    assert os.getpid() not in pids
    assert run_in_processes(os.getpid, [()] * 2, workers=1) == [os.getpid()] * 2  # one worker: this process
    seen = []

    def progress(results, **kw):
        seen.append(kw)
        return results

    for workers in (1, 2):
        assert run_in_processes(operator.neg, [(1,), (2,)], workers=workers, progress=progress) == [-1, -2]
    assert seen == [{"total": 2, "desc": "episodes"}] * 2


def test_a_grid_is_one_csv_of_its_rows_in_order(tmp_path):
    def row(i):
        return [{"i": i, "twice": 2 * i}, {"i": i, "twice": -2 * i}] if i == 2 else {"i": i, "twice": 2 * i}

    rows = run_grid(row, [(1,), (2,), (3,)], workers=1, path=tmp_path / "grid.csv")
    assert [r["twice"] for r in rows] == [2, 4, -4, 6]  # an episode's several rows kept together
    assert read_rows(tmp_path / "grid.csv") == rows
    with pytest.raises(ValueError, match="grid is empty"):
        run_grid(row, [], workers=1)
    with pytest.raises(FileNotFoundError, match="no study results at"):
        read_rows(tmp_path / "none.csv")


def test_bad_workers_fail_before_any_process():
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_in_processes(operator.add, [(1, 2)], workers=0)


def test_rows_round_trip(tmp_path):
    path = write_rows(tmp_path / "deep" / "rows.csv", [{"a": 1, "b": "x"}, {"a": 2, "b": "y"}])
    with open(path, newline="") as handle:
        assert list(csv.DictReader(handle)) == [{"a": "1", "b": "x"}, {"a": "2", "b": "y"}]
    rows = [{"n": 3, "x": 0.5, "whole": 2.0, "text": "gap 3 m", "empty": "", "nan": float("nan")}]
    back = read_rows(write_rows(tmp_path / "typed.csv", rows))[0]
    assert {k: (v, type(v)) for k, v in back.items() if k != "nan"} == {
        "n": (3, int),
        "x": (0.5, float),
        "whole": (2.0, float),
        "text": ("gap 3 m", str),
        "empty": ("", str),
    }
    assert math.isnan(back["nan"])


@dataclasses.dataclass
class Study:
    """The settings the studies share, as their configs spell them."""

    penetration_rates: tuple[float, ...] = (0.2, 0.8)
    merge_inflows: tuple[float, ...] = (200.0, 1200.0)
    gaps: tuple[float, ...] = (1.0, 25.0)
    time_gaps: tuple[float, ...] = (0.6,)
    episode_length: float = 420.0
    seeds: int = 2
    first_seed: int = 1000
    workers: int = 2
    driver: str = "paper-regime"


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(seeds=0), "seeds must be >= 1, got 0"),
        (dict(workers=0), "workers must be >= 1, got 0"),
        (dict(first_seed=-1), "first_seed must be >= 0, got -1"),
        (dict(penetration_rates=(0.2, 1.5)), "penetration_rates must hold values in [0, 1], got 1.5 in (0.2, 1.5)"),
        (dict(merge_inflows=()), "merge_inflows must hold at least one value, got ()"),
        (dict(gaps=(2.5,)), "gaps must hold values on the grid 1, 2, ..., 25 m, got 2.5 in (2.5,)"),
        (dict(gaps=(30.0,)), "gaps must hold values on the grid 1, 2, ..., 25 m, got 30.0"),
        (dict(time_gaps=(0.0,)), "time_gaps must hold values > 0 s, got 0.0"),
        (dict(episode_length=float("nan")), "episode_length must be > 0 s, got nan"),
        (dict(driver="v9"), "driver preset must be one of"),
    ],
)
def test_a_studys_bad_setting_is_named_by_its_flag(change, message):
    check_study(Study())  # the defaults pass
    with pytest.raises(ValueError) as error:
        check_study(dataclasses.replace(Study(), **change))
    assert message in str(error.value)


def test_the_studies_gap_grid_is_the_action_grid():
    from saint_torchrl.environment.actions import GAP_STEP, MAX_GAP, MIN_GAP
    from saint_torchrl.reproduction import studies

    assert studies._RANGES["gap"][:2] == (MIN_GAP, MAX_GAP) and studies.GAP_GRID_STEP == GAP_STEP


def test_a_recorded_episode_counts_as_run_episode_does():
    """One fixed-policy episode recorded (real SUMO): its onsets are run_episode's near-collision events."""
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import run_episode
    from saint_torchrl.reproduction.studies import (
        fixed_policy,
        near_collision_onsets,
        record_episode,
        score_ttc_readings,
        ttc_thresholds,
    )

    def env():  # Base under heavy merging: near collisions from about a minute in
        return SumoHighwayEnv("onramp", penetration_rate=0.0, merge_inflow=2200.0, episode_length=120.0, seed=1000)

    recorder, seen = env(), []
    try:
        keys = ("time_to_collision", "near_collision", "speed")
        recording = record_episode(recorder, fixed_policy(None), keys=keys, each=seen.append)
    finally:
        recorder.close()
    assert set(recording) == {*keys, "valid", "vehicle", "collisions"}  # "valid" kept: it says which slots
    assert recording["speed"].shape == recording["valid"].shape and recording["speed"].shape[0] == len(seen)
    assert recording["vehicle"].shape == (len(seen), recording["valid"].shape[-1])
    assert bool((recording["vehicle"][:, -1] >= 0).any() | recording["valid"][..., -1].any())  # cut to the used
    checked = env()
    try:
        metrics = run_episode(checked, fixed_policy(None))
    finally:
        checked.close()
    assert near_collision_onsets(recording) == metrics["near_collision_events"] > 0
    scores = score_ttc_readings(recording, "event")
    assert len(scores["reward"]) == len(ttc_thresholds())
    assert scores["fn"][0] == metrics["near_collision_events"]  # at TTC* = 0 no warning: every onset a FN
    collisions = int(recording["collisions"].sum())
    assert (scores["reward"] == -(scores["fp"] + 2 * scores["fn"] + 10 * collisions)).all()
