"""An untrained agent is named as such: budgets that train nothing are refused, policy files count the steps.

The refusals are pure config checks (no SUMO); the counts come from real tiny trainings on SUMO.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from saint_torchrl.environment.malformed import MalformedFileError
from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.checkpoints import training_caveat
from saint_torchrl.method.policy_file import load_agents, load_checkpoint
from saint_torchrl.method.training_configs import AgentSettings

ROOT = Path(__file__).resolve().parents[2]
PPO = ROOT / "docs" / "results" / "ppo-onramp-s0-policy.pt"  # written before gradient steps were counted
TINY = dict(total_frames=40, episode_length=20.0, warmup_frames=16, checkpoint_frames=40, logger="none", progress=False)


@pytest.mark.parametrize(
    "config, message",
    [
        (
            TrainConfig(total_frames=10),
            "total_frames=10 trains nothing: DQN learning starts once the replay buffer holds warmup_frames=256 "
            "transitions (one per decision), so the agents would take no gradient step; use total_frames >= 260 "
            "or a smaller warmup_frames",
        ),
        (TrainConfig(total_frames=250), "use total_frames >= 260"),
        (TrainConfig(total_frames=10, warmup_frames=0, updates_per_frame=0.05), "use total_frames >= 20"),
        (TrainConfig(updates_per_frame=0.0), "updates_per_frame must be > 0 (0 takes no gradient step), got 0.0"),
        (TrainConfig(warmup_frames=-1), "warmup_frames must be >= 0, got -1"),
        (TrainConfig(agent=AgentSettings(buffer_size=100)), "agent.buffer_size (100) must be >= warmup_frames (256)"),
    ],
)
def test_a_budget_that_trains_nothing_is_refused_with_its_numbers(config, message):
    with pytest.raises(ValueError) as error:
        config.validate()
    assert message in str(error.value)


@pytest.mark.parametrize(
    "settings, steps",
    [
        (dict(), 41_750),  # the paper's 100 episodes: 4175 batches of 10 after the 26 that fill the buffer
        (dict(total_frames=260), 10),  # the first batch past the warm-up trains at once
        (dict(total_frames=40, warmup_frames=16), 30),
        (dict(total_frames=40, warmup_frames=16, updates_per_frame=0.25), 7),
        (dict(total_frames=100, warmup_frames=0, frames_per_batch=20, workers=2), 100),
    ],
)
def test_the_gradient_steps_of_a_budget(settings, steps):
    cfg = TrainConfig(**settings)
    cfg.validate()
    assert cfg.gradient_steps() == steps


def test_a_run_records_its_gradient_steps_and_a_resumed_one_goes_on_counting(tmp_path):
    """The policy file, the checkpoint and the summary count what the loop took, as gradient_steps() foresees."""
    out = tmp_path / "run"
    cfg = TrainConfig(method="saint", out_dir=str(out), **TINY)
    summary = train(cfg)
    assert summary["updates"] == {"acc": 30, "ttc": 30} == dict.fromkeys(("acc", "ttc"), cfg.gradient_steps())
    assert load_checkpoint(out / "checkpoint.pt")["updates"] == {"acc": 30, "ttc": 30}
    assert torch.load(out / "policy.pt", weights_only=True)["updates"] == {"acc": 30, "ttc": 30}
    longer = dataclasses.replace(cfg, resume=True, total_frames=80)
    assert train(longer)["updates"] == {"acc": 70, "ttc": 70} == dict.fromkeys(("acc", "ttc"), longer.gradient_steps())
    _, trained = load_agents(out / "policy.pt")
    assert trained["trained_updates"] == {"acc": 70, "ttc": 70}
    assert "few gradient steps (acc 70, ttc 70 gradient steps" in training_caveat(trained["trained_updates"])


def test_a_checkpoint_from_before_the_count_resumes_into_an_unknown_count(tmp_path):
    out = tmp_path / "run"
    cfg = TrainConfig(method="zhu", out_dir=str(out), **TINY)
    train(cfg)
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    del state["updates"]  # as every checkpoint written before gradient steps were counted
    torch.save(state, out / "checkpoint.pt")
    assert train(dataclasses.replace(cfg, resume=True, total_frames=80))["updates"] is None
    assert "updates" not in torch.load(out / "policy.pt", weights_only=True)
    assert load_agents(out / "policy.pt")[1]["trained_updates"] is None


def test_an_older_policy_file_loads_with_its_count_unknown():
    for path in (PPO, ROOT / "docs" / "results" / "iso-time-gap-segment-delay" / "saint-onramp-s0-policy.pt"):
        _, trained = load_agents(path)
        assert trained["trained_updates"] is None and training_caveat(None) is None


@pytest.mark.parametrize("updates", ["many", {"acc": -1}, {"acc": 1.5}, {"acc": True}, [3]])
def test_a_policy_file_with_a_bad_count_is_refused_in_one_line(tmp_path, updates):
    state = torch.load(PPO, weights_only=True)
    state["updates"] = updates
    path = tmp_path / "policy.pt"
    torch.save(state, path)
    with pytest.raises(MalformedFileError, match=r"whose updates is .*, not gradient steps per agent; pass a policy"):
        load_agents(path)


def test_no_or_few_steps_make_a_caveat():
    assert "no gradient step" in training_caveat({"acc": 0, "ttc": 0})
    assert "few gradient steps" in training_caveat({"acc": 999, "ttc": 5000})
    assert training_caveat({"acc": 1000, "ttc": 1000}) is None
