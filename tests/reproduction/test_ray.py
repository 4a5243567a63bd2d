"""The sweep on Ray: a local cluster the test starts itself, the same rows as the process pool."""

from __future__ import annotations

import os

import pytest

from saint_torchrl.reproduction import RunSpec, load_results, run_sweep

ray = pytest.importorskip("ray")

# what a seed does not reproduce: where and how long a run took
NOT_REPRODUCED = {"pid", "wall_s", "decision_ms"}


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def specs():
    return [
        RunSpec.make(
            experiment="e",
            method=method,
            scenario="onramp",
            x=0.2,
            run=run,
            seed=10_000 + run,
            penetration_rate=0.2,
            episode_length=15.0,
        )
        for run in range(2)
        for method in ("base", "random")
    ]


def test_ray_tasks_write_the_rows_the_process_pool_writes(cluster, tmp_path):
    local = run_sweep(specs(), tmp_path / "process.jsonl", workers=2)
    remote = run_sweep(specs(), tmp_path / "ray.jsonl", workers=2, backend="ray")
    assert set(local) == set(remote) and len(remote) == 4
    for run_id, row in remote.items():
        assert row["pid"] != os.getpid()  # in Ray's worker processes
        same = {k: v for k, v in row.items() if k not in NOT_REPRODUCED}
        assert same == {k: v for k, v in local[run_id].items() if k not in NOT_REPRODUCED}
    # resume: a rerun on Ray finds every run done, a lost run is redone
    lines = (tmp_path / "ray.jsonl").read_text().splitlines()
    (tmp_path / "ray.jsonl").write_text("\n".join(lines[:-1]) + "\n")
    again = run_sweep(specs(), tmp_path / "ray.jsonl", workers=2, backend="ray")
    assert set(again) == set(remote) and len(load_results(tmp_path / "ray.jsonl")) == 4


def test_a_bad_backend_is_refused_before_any_run(tmp_path):
    with pytest.raises(ValueError, match="backend must be one of"):
        run_sweep(specs(), tmp_path / "bad.jsonl", backend="dask")
    assert not (tmp_path / "bad.jsonl").exists()
