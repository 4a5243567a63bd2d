"""PPO swapped in: it learns what it can learn, and its runs are as the DQN recipe's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from saint_torchrl import RewardTransform, SumoHighwayEnv
from saint_torchrl.environment import action_of_gap
from saint_torchrl.method.agents import acc_next_observation
from saint_torchrl.method.policy_file import load_agents
from saint_torchrl.method.ppo import PPOConfig, PPOSettings, gradient_steps, make_ppo_agents, ppo_update, train_ppo
from saint_torchrl.reproduction import make_policy

PREFERRED_GAP = 18.0  # m


class PrefersOneGap(RewardTransform):
    """+1 for the preferred gap, 0 otherwise: a target PPO can learn in a few batches."""

    def reward(self, tensordict, traffic):
        chosen = tensordict["acc", "action"] == action_of_gap(PREFERRED_GAP)
        return chosen.float().reshape(*tensordict.batch_size, 1)


def test_ppo_learns_a_gap_it_is_rewarded_for():
    torch.manual_seed(0)
    settings = PPOSettings(lr=3e-3, epochs=8, entropy_coef=0.0)
    agents = make_ppo_agents("zhu", settings)
    env = TransformedEnv(
        SumoHighwayEnv("onramp", seed=0, episode_length=40.0, max_vehicles=300),
        Compose(StepCounter(), PrefersOneGap(("acc", "reward"))),
    )
    collector = Collector(
        env, agents.policy, frames_per_batch=200, total_frames=1600, auto_register_policy_transforms=False
    )
    try:
        for data in collector:
            acc_next_observation(data)
            steps = (
                data.exclude("traffic", ("next", "traffic"))
                .unsqueeze(0)
                .select(
                    ("acc", "observation"),
                    ("acc", "action"),
                    ("acc", "action_log_prob"),
                    ("next", "acc", "observation"),
                    ("next", "acc", "reward"),
                    ("next", "done"),
                    ("next", "terminated"),
                )
            )
            ppo_update(agents["acc"], steps, settings)
    finally:
        collector.shutdown()
        env.close()
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        chosen = agents.policy(data.select("observation").clone())["acc", "action"]
    share = (chosen == action_of_gap(PREFERRED_GAP)).float().mean().item()
    assert share > 0.5  # sampled, from 1 in 25 before learning
    greedy = agents.greedy_policy(data.select("observation").clone())["acc", "action"]
    assert (greedy == action_of_gap(PREFERRED_GAP)).all()


@pytest.fixture(autouse=True)
def offline_wandb(monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb-config"))


SHORT = dict(
    total_frames=240,
    episode_length=60.0,
    frames_per_batch=120,
    checkpoint_frames=120,
    agent=PPOSettings(epochs=2),
    progress=False,
)


def test_ppo_run_logs_checkpoints_resumes_and_evaluates(tmp_path):
    out = tmp_path / "ppo"
    run = train_ppo(PPOConfig(out_dir=str(out), logger="both", **SHORT))
    assert run["frames"] == 240 and run["episodes"] == 4 and run["algorithm"] == "ppo"
    scalars = out / "csv" / "ppo" / "scalars"
    for name in ("mean_speed", "near_collisions", "acc/loss", "ttc/loss", "acc/episode_reward", "ttc/entropy"):
        assert len((scalars / f"{name}.csv").read_text().splitlines()) >= 2, name
    assert list((out / "wandb").glob("offline-run-*"))
    resumed = train_ppo(PPOConfig(out_dir=str(out), logger="csv", resume=True, **{**SHORT, "total_frames": 360}))
    assert resumed["frames"] == 360 and json.loads((out / "summary.json").read_text())["episodes"] == 6
    # a minibatch step per epoch, batch after batch, resumed or not: counted in the policy file too
    per_batch = gradient_steps(120, SHORT["agent"])
    assert resumed["updates"]["acc"] == 3 * per_batch == load_agents(out / "policy.pt")[1]["trained_updates"]["acc"]
    assert resumed["updates"]["ttc"] > 0
    from saint_torchrl.method import TrainConfig, train

    train(
        TrainConfig(
            out_dir=str(tmp_path / "dqn"), logger="none", total_frames=20, warmup_frames=10, episode_length=10.0
        )
    )
    with pytest.raises(ValueError, match="dqn run with the ppo recipe"):  # a DQN run is not resumed as PPO
        train_ppo(PPOConfig(out_dir=str(tmp_path / "dqn"), logger="none", resume=True, **SHORT))
    policy = make_policy("ppo", out / "policy.pt")
    env = SumoHighwayEnv("onramp", seed=3, episode_length=5.0)
    try:
        td = policy(env.reset())
        assert 0 <= int(td["acc", "action"]) < 25 and 0 <= int(td["ttc", "action"]) < 21
    finally:
        env.close()
    with pytest.raises(ValueError, match="needs a dqn saint checkpoint"):
        make_policy("saint", out / "policy.pt")


def test_bad_ppo_config_fails_before_simulation(tmp_path):
    with pytest.raises(ValueError, match="agent.lmbda must be in"):
        train_ppo(PPOConfig(out_dir=str(tmp_path), **{**SHORT, "agent": PPOSettings(lmbda=1.5)}))
    with pytest.raises(ValueError, match="multiple of ttc_period"):
        PPOConfig(ttc_period=7, frames_per_batch=120).validate()
    assert not Path(tmp_path / "policy.pt").exists()


def test_a_dqn_acc_agent_under_a_ppo_ttc_agent():
    from tensordict import TensorDict

    from saint_torchrl.method.agents import make_hierarchical_policy
    from saint_torchrl.method.training import make_agents

    dqn, ppo = make_agents("saint"), make_ppo_agents("saint")
    policy = make_hierarchical_policy(dqn["acc"].actor, ppo["ttc"].actor, acc_explore=dqn["acc"].explore)
    td = policy(TensorDict({"observation": torch.rand(4, 13)}, batch_size=[4]))
    assert td["ttc", "action_log_prob"].shape == (4,) and td["acc", "action_value"].shape == (4, 25)


def test_a_ppo_policy_recorded_with_flat_settings_loads():
    """The committed PPO policy predates the nested ``agent``: its settings move there on load."""
    from saint_torchrl.method.policy_file import load_agents

    agents, cfg = load_agents("docs/results/ppo-onramp-s0-policy.pt")
    assert cfg["algorithm"] == "ppo" and cfg["agent"] == {**vars(PPOSettings()), "hidden": 64}
    assert "hidden" not in cfg and sorted(agents) == ["acc", "ttc"]
