"""PPO-Lagrangian: the multiplier follows the constraint, lambda = 0 is PPO, a real run logs, resumes, evaluates."""

from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.method.agents import ACC_OBSERVATION_KEY
from saint_torchrl.method.lagrangian import (
    LagrangeMultiplier,
    PPOLagrangianConfig,
    constrained_update,
    lagrangian_advantage,
    make_lagrangian_agents,
    train_ppo_lagrangian,
)
from saint_torchrl.method.policy_file import load_agents, load_checkpoint
from saint_torchrl.method.ppo import PPOSettings, estimate_advantage, make_ppo_agents, ppo_update
from saint_torchrl.method.training import ttc_periods
from saint_torchrl.reproduction.evaluation import make_policy


def test_lambda_rises_while_the_cost_exceeds_the_limit_and_falls_to_zero_below_it():
    multiplier = LagrangeMultiplier(cost_limit=10.0, init=0.0, lr=0.05)
    above = [multiplier.update(25.0) for _ in range(30)]  # a synthetic episode cost over the limit
    assert all(later > earlier for earlier, later in zip([0.0, *above], above))
    below = [multiplier.update(2.0) for _ in range(200)]  # and under it
    assert below[-1] == 0.0 and min(below) == 0.0
    assert all(value == 0.0 for value in below[below.index(0.0) :])  # projected: never negative, stays at 0
    assert multiplier.update(10.0) == 0.0  # at the limit nothing pushes it


def acc_steps(seed: int, steps: int = 48) -> TensorDict:
    """A synthetic batch of the ACC agent's steps ``[1, T]``: actions from the actor, rewards and costs drawn."""
    generator = torch.Generator().manual_seed(seed)
    observation = torch.rand(1, steps + 1, 13, generator=generator)
    done = torch.zeros(1, steps, 1, dtype=torch.bool)
    done[0, steps // 2 - 1] = done[0, -1] = True
    return TensorDict(
        {
            ACC_OBSERVATION_KEY: observation[:, :-1],
            "next": {
                ACC_OBSERVATION_KEY: observation[:, 1:],
                ("acc", "reward"): torch.randn(1, steps, 1, generator=generator),
                "cost": torch.randint(0, 30, (1, steps, 1), generator=generator).float(),
                "done": done,
                "terminated": torch.zeros_like(done),
            },
        },
        batch_size=[1, steps],
    )


def with_actions(learner, steps: TensorDict) -> TensorDict:
    with torch.no_grad():
        return learner.actor(steps)


def test_the_update_is_ppos_when_lambda_is_zero_and_not_otherwise():
    settings = PPOSettings(epochs=2, minibatch_size=16)
    torch.manual_seed(0)
    ppo = make_ppo_agents("zhu", settings)["acc"]
    torch.manual_seed(0)
    constrained = make_lagrangian_agents("zhu", settings)["acc"]
    assert all(torch.equal(a, b) for a, b in zip(ppo.actor.parameters(), constrained.actor.parameters()))
    steps = with_actions(ppo, acc_steps(1))

    # the loss: the Lagrangian advantage at lambda = 0 gives PPO's clipped objective
    plain, lagrangian = steps.clone(), steps.clone()
    estimate_advantage(ppo, plain)
    estimate_advantage(constrained, lagrangian)
    with torch.no_grad():
        constrained.cost_estimator(lagrangian)
    advantage = lagrangian_advantage(lagrangian["acc", "advantage"], lagrangian["acc", "cost_advantage"], 0.0)
    lagrangian.set(("acc", "advantage"), advantage)
    ppo_terms, lagrangian_terms = ppo.loss(plain.reshape(-1)), constrained.loss(lagrangian.reshape(-1))
    for key in ("loss_objective", "loss_critic", "loss_entropy"):
        assert torch.allclose(ppo_terms[key], lagrangian_terms[key], atol=1e-6), key

    # the update: the same minibatches (the same seed) move the actor as PPO's do
    torch.manual_seed(7)
    ppo_update(ppo, steps.clone(), settings)
    torch.manual_seed(7)
    logs = constrained_update(constrained, steps.clone(), settings, 0.0)
    assert logs["loss_cost_critic"] > 0
    for a, b in zip(ppo.actor.parameters(), constrained.actor.parameters()):
        assert torch.allclose(a, b, atol=1e-5)
    torch.manual_seed(7)
    constrained_update(constrained, steps.clone(), settings, 5.0)  # a cost-averse step moves it elsewhere
    torch.manual_seed(7)
    ppo_update(ppo, steps.clone(), settings)
    pairs = zip(ppo.actor.parameters(), constrained.actor.parameters())
    assert not all(torch.allclose(a, b, atol=1e-5) for a, b in pairs)


def test_a_ttc_period_sums_the_cost_as_it_sums_the_reward():
    data = TensorDict(
        {
            "observation": torch.zeros(4, 13),
            ("ttc", "action"): torch.zeros(4, dtype=torch.int64),
            "step_count": torch.arange(4).unsqueeze(-1),
            "next": {
                "observation": torch.zeros(4, 13),
                ("ttc", "reward"): torch.ones(4, 1),
                "cost": torch.tensor([[1.0], [2.0], [3.0], [4.0]]),
                "done": torch.zeros(4, 1, dtype=torch.bool),
                "terminated": torch.zeros(4, 1, dtype=torch.bool),
            },
        },
        batch_size=[4],
    )
    periods = ttc_periods(data, 2, 0.5, extra_rewards=(("next", "cost"),))
    assert periods["next", "cost"].flatten().tolist() == [1.0 + 0.5 * 2.0, 3.0 + 0.5 * 4.0]
    assert periods["next", "ttc", "reward"].flatten().tolist() == [1.5, 1.5]


SHORT = dict(
    method="zhu",
    total_frames=200,
    episode_length=50.0,
    frames_per_batch=100,
    checkpoint_frames=100,
    agent=PPOSettings(epochs=1),
    cost_limit=5.0,
    progress=False,
)


def test_a_ppo_lagrangian_run_logs_lambda_and_episode_cost_resumes_and_evaluates(tmp_path):
    out = tmp_path / "ppolag"
    run = train_ppo_lagrangian(PPOLagrangianConfig(out_dir=str(out), logger="csv", **SHORT))
    assert run["frames"] == 200 and run["episodes"] == 4 and run["algorithm"] == "ppo_lagrangian"
    scalars = out / "csv" / "ppolag" / "scalars"
    for name in ("lagrangian", "episode_cost", "cost", "acc/episode_reward", "acc/loss_cost_critic"):
        assert len((scalars / f"{name}.csv").read_text().splitlines()) >= 2, name
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["lagrangian"]["cost_limit"] == 5.0 and float(state["lagrangian"]["multiplier"]) >= 0
    assert all("episode_cost" in entry and "lagrangian" in entry for entry in state["history"])

    with pytest.raises(ValueError, match=r"cost_limit: 5\.0 -> 9\.0"):  # the constraint is the run's
        train_ppo_lagrangian(PPOLagrangianConfig(out_dir=str(out), resume=True, **{**SHORT, "cost_limit": 9.0}))
    resumed = train_ppo_lagrangian(PPOLagrangianConfig(out_dir=str(out), resume=True, **{**SHORT, "total_frames": 300}))
    assert resumed["frames"] == 300 and json.loads((out / "summary.json").read_text())["episodes"] == 6

    agents, cfg = load_agents(out / "checkpoint.pt")  # the cost critic travels in the checkpoint
    assert cfg["algorithm"] == "ppo_lagrangian" and "cost_critic" in agents["acc"].state_dict()
    policy = make_policy("mine", out / "policy.pt")  # evaluate.py --agent mine=...: as any agent
    env = SumoHighwayEnv("onramp", seed=3, episode_length=5.0)
    try:
        assert 0 <= int(policy(env.reset())["acc", "action"]) < 25
    finally:
        env.close()


def test_a_negative_cost_limit_fails_before_any_simulation(tmp_path):
    with pytest.raises(ValueError, match="cost_limit must be a number >= 0, got -1.0"):
        train_ppo_lagrangian(PPOLagrangianConfig(out_dir=str(tmp_path / "run"), **{**SHORT, "cost_limit": -1.0}))
    assert not (tmp_path / "run").exists()
