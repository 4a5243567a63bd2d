"""The studies' shared plumbing: episodes in spawned worker processes, rows in a CSV."""

from __future__ import annotations

import csv
import operator
import os

import pytest

from saint_torchrl.reproduction.studies import run_in_processes, write_rows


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
