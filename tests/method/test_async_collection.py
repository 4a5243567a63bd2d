"""Asynchronous collection: a worker process collects while the learner updates, reproducibly.

The policy acts one batch behind the learner, and at a point fixed by the batches, not by
timing: a learner slowed down on purpose trains the same bits. Real SUMO, real processes.
"""

from __future__ import annotations

import dataclasses
import time

import pytest
import torch
from torchrl.collectors import MultiAsyncCollector

from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.dqn_update import DQNUpdate
from saint_torchrl.method.ppo import PPOConfig
from saint_torchrl.method.training import AgentSettings

RUN = dict(
    total_frames=120,
    episode_length=60.0,
    warmup_frames=40,
    frames_per_batch=20,
    checkpoint_frames=10**9,
    logger="none",
    progress=False,
    seed=4,
    # greedy from the start and quick to learn: the actions depend on the weights the worker holds
    agent=AgentSettings(eps_init=0.01, lr=1e-2),
)


def trained_actors(out, **settings) -> dict:
    cfg = TrainConfig(out_dir=str(out), **{**RUN, **settings})
    assert train(cfg)["frames"] == cfg.total_frames
    return torch.load(out / "policy.pt", weights_only=False)["actors"]


def same_weights(first: dict, second: dict) -> bool:
    pairs = ((value, second[agent][key]) for agent, tensors in first.items() for key, value in tensors.items())
    return all(torch.equal(mine, theirs) for mine, theirs in pairs)


def test_asynchronous_collection_does_not_depend_on_timing(tmp_path, monkeypatch):
    quick = trained_actors(tmp_path / "quick", async_collection=True)
    update = DQNUpdate.__call__

    def slow_update(self, steps):  # the worker finishes its batch long before the learner is done
        time.sleep(0.4)
        return update(self, steps)

    monkeypatch.setattr(DQNUpdate, "__call__", slow_update)
    slow = trained_actors(tmp_path / "slow", async_collection=True)
    assert same_weights(quick, slow)
    # and the weights do reach the worker: one that keeps its first weights collects other batches
    monkeypatch.setattr(MultiAsyncCollector, "update_policy_weights_", lambda self, *args, **kwargs: None)
    frozen = trained_actors(tmp_path / "frozen", async_collection=True)
    assert not same_weights(quick, frozen)


def test_asynchronous_collection_is_refused_where_it_cannot_be_reproducible():
    with pytest.raises(ValueError, match="async_collection needs workers=1"):
        TrainConfig(async_collection=True, workers=2).validate()
    # on-policy: PPO learns from the batch its current policy collected, so it has no such setting
    assert "async_collection" not in {field.name for field in dataclasses.fields(PPOConfig)}


@pytest.mark.slow
def test_an_asynchronous_run_resumes_reproducibly(tmp_path):
    import shutil

    trained_actors(tmp_path / "first", async_collection=True, total_frames=60)
    shutil.copytree(tmp_path / "first", tmp_path / "second")
    resumed = [trained_actors(tmp_path / name, async_collection=True, resume=True) for name in ("first", "second")]
    assert same_weights(*resumed)
