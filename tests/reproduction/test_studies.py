"""The studies' shared plumbing: episodes in spawned worker processes, rows in a CSV."""

from __future__ import annotations

import csv
import dataclasses
import operator
import os

import pytest

from saint_torchrl.reproduction.studies import check_study, run_in_processes, write_rows


def test_results_come_back_in_order_from_other_processes():
    assert run_in_processes(operator.add, [(1, 2), (3, 4), (5, 6)], workers=2) == [3, 7, 11]
    pids = run_in_processes(os.getpid, [()] * 2, workers=1)  # really another process
    assert os.getpid() not in pids
    seen = []
    run_in_processes(operator.neg, [(1,), (2,)], workers=1, progress=lambda it, **kw: (seen.append(kw), it)[1])
    assert seen == [{"total": 2, "desc": "episodes"}]


def test_bad_workers_fail_before_any_process():
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_in_processes(operator.add, [(1, 2)], workers=0)


def test_rows_round_trip(tmp_path):
    path = write_rows(tmp_path / "deep" / "rows.csv", [{"a": 1, "b": "x"}, {"a": 2, "b": "y"}])
    with open(path, newline="") as handle:
        assert list(csv.DictReader(handle)) == [{"a": "1", "b": "x"}, {"a": "2", "b": "y"}]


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
