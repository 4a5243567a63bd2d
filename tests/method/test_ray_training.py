"""Training collection on TorchRL's Ray backend: a local cluster, one SUMO per Ray actor."""

from __future__ import annotations

import pytest
import torch

from saint_torchrl.method import TrainConfig, train

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


# a training on a local Ray cluster takes about a minute: the slow tier (-m slow); the fast tier keeps
# Ray's sweeps (tests/reproduction/test_ray.py) and the bad-backend check below
@pytest.mark.slow
def test_ray_workers_train_what_process_workers_train(cluster, tmp_path):
    def run(backend):
        out = tmp_path / backend
        summary = train(
            TrainConfig(
                out_dir=str(out),
                logger="none",
                workers=2,
                backend=backend,
                frames_per_batch=20,
                total_frames=160,
                episode_length=40.0,
                warmup_frames=64,
                progress=False,
            )
        )
        assert summary["frames"] == 160 and summary["episodes"] == 4
        return torch.load(out / "policy.pt", weights_only=False)["actors"]

    on_ray, on_processes = run("ray"), run("process")
    for agent, tensors in on_ray.items():  # same seeds, same exploration, same batches
        for key, value in tensors.items():
            assert torch.equal(value, on_processes[agent][key]), (agent, key)


def test_a_bad_backend_fails_before_any_simulation(tmp_path):
    with pytest.raises(ValueError, match="backend must be one of"):
        train(TrainConfig(out_dir=str(tmp_path), backend="slurm", total_frames=10))
