"""SAINT-ACC over DRAC: R_s's DRAC analogue, the method's rewards, a run that trains and evaluates like saint's."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.rewards import ACCReward, log_drac_penalty, log_ttc_penalty
from saint_torchrl.method.training import make_env
from saint_torchrl.reproduction.evaluation import make_policy


@settings(max_examples=50, deadline=None)
@given(
    gap=st.floats(0.5, 100.0),
    closing=st.floats(0.1, 15.0),
    drac_star=st.floats(0.5, 10.0),
)
def test_the_drac_term_is_r_s_against_a_ttc_threshold_that_grows_with_the_closing_speed(gap, closing, drac_star):
    """DRAC = dv / (2 TTC): log(DRAC* / DRAC) = log(TTC / TTC') with TTC' = dv / (2 DRAC*)."""
    drac = torch.tensor([closing**2 / (2 * gap)], dtype=torch.float64)
    ttc = torch.tensor([gap / closing], dtype=torch.float64)
    valid = torch.tensor([True])
    by_drac = log_drac_penalty(drac, drac_star, valid, min_drac=1e-6, max_drac=1e9)
    by_ttc = log_ttc_penalty(ttc, closing / (2 * drac_star), valid, min_ttc=1e-9)
    assert torch.allclose(by_drac, by_ttc, atol=1e-9)
    assert float(by_drac) <= 0.0


def test_r_s_over_drac_penalises_the_vehicles_above_drac_star():
    drac = torch.tensor([[[0.0, 2.0, 6.0, float("inf")], [12.0, 0.0, 0.0, 0.0]]])  # [batch, K, S]
    traffic = TensorDict(drac=drac, valid=torch.ones(1, 2, 4, dtype=torch.bool), batch_size=[1])
    reward = ACCReward(measure="drac", decision_interval=1.0, accel_bound=2.6)
    r_s = reward.safety(torch.tensor([[3.0]]), traffic)
    expected = (torch.log(torch.tensor(3 / 6)) + torch.log(torch.tensor(3 / 50)) + torch.log(torch.tensor(3 / 12))) / 2
    assert torch.allclose(r_s, expected.reshape(1, 1))
    assert float(reward.safety(torch.tensor([[10.0]]), traffic)) > float(r_s)  # a laxer DRAC* penalises less
    assert float(reward.safety(torch.tensor([[0.0]]), traffic)) < float(r_s)  # DRAC* = 0 warns on every closing one


def test_saint_drac_rewards_read_drac_and_refuse_a_timed_reading():
    env = make_env("saint_drac", seed=0, episode_length=4.0)
    try:
        transforms = {type(t).__name__: t for t in env.transform}
        assert transforms["TTCReward"].measure.key == "drac" and transforms["ACCReward"].measure.key == "drac"
        assert ("traffic", "drac") in transforms["ACCReward"].in_keys
        td = env.rollout(3)
        assert td["next", "acc", "reward"].shape == (3, 1) and td["next", "ttc", "reward"].shape == (3, 1)
    finally:
        env.close()
    with pytest.raises(ValueError, match="reading='predictive' .* DRAC is in m/s\\^2"):
        make_env("saint_drac", ttc_reading="predictive", episode_length=4.0)


def test_saint_drac_trains_and_evaluates_like_saint(tmp_path):
    out = tmp_path / "saint_drac"
    cfg = TrainConfig(
        method="saint_drac", out_dir=str(out), logger="none", total_frames=20, warmup_frames=8, episode_length=10.0
    )
    run = train(cfg)
    assert run["method"] == "saint_drac" and run["frames"] == 20
    policy = make_policy("saint_drac", out / "policy.pt")
    env = SumoHighwayEnv("onramp", seed=3, episode_length=5.0)
    try:
        td = policy(env.reset())
        assert 0 <= int(td["ttc", "action"]) < 21 and 0.0 <= float(td["ttc", "threshold"]) <= 10.0
    finally:
        env.close()
    with pytest.raises(ValueError, match="needs a dqn saint checkpoint"):
        make_policy("saint", out / "policy.pt")
