"""The trained ablation: SAINT-ACC's ACC agent trained alone with TTC* held, on real SUMO, then evaluated."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from saint_torchrl.environment.actions import MAX_TTC_THRESHOLD
from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.policy_file import load_agents
from saint_torchrl.method.rewards import read_threshold
from saint_torchrl.method.training import make_agents, make_env
from saint_torchrl.method.training_configs import MAX_HELD_THRESHOLD, SETTINGS_BEFORE_THEY_EXISTED, held_threshold
from saint_torchrl.reproduction import SweepPlan, build_specs, make_policy

TINY = dict(total_frames=40, episode_length=20.0, warmup_frames=16, checkpoint_frames=40, logger="none", progress=False)


@pytest.fixture(scope="module")
def ablation_run(tmp_path_factory):
    """A tiny ablation_trained run that holds TTC* at 2 s (not the default 4 s, so that it shows)."""
    root = tmp_path_factory.mktemp("ablation")
    cfg = TrainConfig(
        method="ablation_trained", ablation_threshold=2.0, out_dir=str(root / "ablation_trained-onramp-s0")
    )
    train(dataclasses.replace(cfg, **TINY))
    return root


def test_the_held_threshold_is_the_ttc_agents_range():
    assert MAX_HELD_THRESHOLD == MAX_TTC_THRESHOLD  # settings.py cannot import the torch-side constant
    with pytest.raises(ValueError, match=r"ablation_threshold must be in \(0, 10\] s"):
        TrainConfig(method="ablation_trained", ablation_threshold=12.0).validate()
    with pytest.raises(ValueError, match="method must be one of"):
        held_threshold("ablation")  # the evaluation-only (substituted) ablation is not a training method


def test_its_env_scores_the_acc_agent_alone_under_the_held_threshold():
    agents = make_agents("ablation_trained", ablation_threshold=2.0)
    assert list(agents) == ["acc"]  # no TTC agent to train
    env = make_env("ablation_trained", seed=3, episode_length=6)
    try:
        rollout = env.rollout(3, agents.policy)
    finally:
        env.close()
    assert ("next", "ttc", "reward") not in rollout.keys(True)
    assert rollout["next", "acc", "reward"].shape == (3, 1)
    assert torch.equal(read_threshold(rollout), torch.full((3, 1), 2.0))  # what ACCReward read


def test_trained_agent_acts_under_its_threshold_and_loads_only_as_itself(ablation_run):
    path = ablation_run / "ablation_trained-onramp-s0" / "policy.pt"
    agents, cfg = load_agents(path)
    assert cfg["method"] == "ablation_trained" and cfg["ablation_threshold"] == 2.0 and list(agents) == ["acc"]
    policy = make_policy("ablation_trained", path)
    env = make_env("ablation_trained", seed=1, episode_length=2)
    try:
        decision = policy(env.reset())
    finally:
        env.close()
    assert float(read_threshold(decision)) == 2.0  # the TTC* it was trained with, not Zhu's 4 s
    with pytest.raises(ValueError, match="needs a dqn saint checkpoint"):
        make_policy("saint", path)
    with pytest.raises(ValueError, match="needs a dqn ablation_trained checkpoint"):
        make_policy("ablation_trained", _saint_policy(ablation_run))


def _saint_policy(root):
    """A tiny SAINT-ACC run beside the ablation (the wrong kind of checkpoint for ablation_trained)."""
    out = root / "saint-onramp-s0"
    if not (out / "policy.pt").is_file():
        train(TrainConfig(out_dir=str(out), **TINY))
    return out / "policy.pt"


def test_penetration_sweeps_evaluate_it_unless_switched_off(ablation_run, tmp_path):
    _saint_policy(ablation_run)
    plan = SweepPlan(
        experiments=("penetration_on",),
        methods=("saint", "ablation", "ablation_trained"),
        penetration_rates=(0.2,),
        runs=2,
        episode_length=20.0,
        checkpoint_dir=str(ablation_run),
        out_dir=str(tmp_path),
    )
    experiment, specs = build_specs(plan)["penetration_on"]
    assert experiment.methods == ("saint", "ablation", "ablation_trained")
    trained = [spec for spec in specs if spec.method == "ablation_trained"]
    assert len(trained) == 2 and all(
        spec.checkpoint.endswith("ablation_trained-onramp-s0/policy.pt") for spec in trained
    )
    switched_off = dataclasses.replace(plan, trained_ablation=False)
    with pytest.raises(ValueError, match=r"not \('ablation_trained',\).*trained_ablation is off"):
        build_specs(switched_off)  # asked for by name but switched off: said, not dropped
    experiment, specs = build_specs(dataclasses.replace(switched_off, methods=("saint", "ablation")))["penetration_on"]
    assert experiment.methods == ("saint", "ablation")


def test_a_sweep_without_its_checkpoints_says_how_to_get_them(tmp_path):
    plan = SweepPlan(experiments=("penetration_on",), methods=("ablation_trained",), checkpoint_dir=str(tmp_path))
    with pytest.raises(FileNotFoundError, match="--method ablation_trained .*--no-trained-ablation"):
        build_specs(plan)


def test_sweeps_recorded_before_it_existed_evaluated_no_trained_ablation():
    assert SETTINGS_BEFORE_THEY_EXISTED["trained_ablation"] is False
    saved = {"experiments": ["penetration_on"], "runs": 3}
    assert SweepPlan.from_dict(saved).trained_ablation is False
    assert SweepPlan.from_dict({**saved, "trained_ablation": True}).trained_ablation is True
