"""Reward transforms on hand-computed tensordicts, and inside real envs."""

from __future__ import annotations

import functools
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, ParallelEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.safety import SafetyMeasure
from saint_torchrl.environment.traffic import TrafficSummary
from saint_torchrl.method.rewards import ACCReward, TTCReward, ZhuReward, lognormal_pdf

INF = float("inf")
# what an env would tell a transform: crafted tensordicts have no env to read it from
PAPER_ENV = dict(decision_interval=1.0, accel_bound=2.6)


def crafted(threshold=None, ttc_action=None):
    """Two sub-steps, three slots: slot 2 is empty."""
    traffic = TensorDict(
        {
            "valid": torch.tensor([[True, True, False], [True, True, False]]),
            "time_to_collision": torch.tensor([[1.0, 5.0, 0.5], [INF, 2.0, 0.5]]),
            "near_collision": torch.tensor([[False, True, True], [True, False, False]]),
            "speed": torch.tensor([[10.0, 20.0, 0.0], [10.0, 20.0, 0.0]]),
            "gap": torch.tensor([[15.0, 30.0, INF], [INF, 40.0, INF]]),
            "equipped": torch.tensor([True, False, False]),
            "jerk": torch.tensor([2.0, 4.0, 0.0]),
            "jerk_valid": torch.tensor([True, True, False]),
            "collisions": torch.tensor([1]),
            "equipped_collisions": torch.tensor([1]),
            "travel_time": torch.tensor([60.0]),
            "congested_travel_time": torch.tensor([1500.0 / 18.0]),
            "segment_delay": torch.tensor([20.0]),  # both readings of R_e say +1 here
            "congested_delay": torch.tensor([1500.0 / 18.0 - 1500.0 / 33.33]),
        },
        batch_size=[],
    )
    td = TensorDict({}, batch_size=[])
    if threshold is not None:
        td["ttc", "threshold"] = torch.tensor([threshold])
    if ttc_action is not None:
        td["ttc", "action"] = torch.tensor(ttc_action)
    return td, TensorDict({"traffic": traffic}, batch_size=[])


def reward(transform, td, next_td):
    return transform._step(td, next_td.clone()).get(transform.reward_key).item()


def test_ttc_reward_counts_false_positives_negatives_and_collisions():
    td, next_td = crafted(threshold=3.0)
    # valid samples (ttc, near): (1, F) FP; (5, T) FN; (inf, T) FN; (2, F) FP -> FP 2, FN 2, AC 1
    literal = "instantaneous"  # the per-sub-step reading these counts are written for
    assert reward(TTCReward(reading=literal), td, next_td) == pytest.approx(-(1 * 2 + 2 * 2 + 10 * 1))
    assert reward(TTCReward(alpha=(0, 0, 1), reading=literal), td, next_td) == pytest.approx(-1)


def test_threshold_falls_back_to_the_ttc_action():
    td, next_td = crafted(ttc_action=6)  # 0.5 * 6 = 3 s
    assert reward(TTCReward(reading="instantaneous"), td, next_td) == pytest.approx(-16)
    with pytest.raises(KeyError, match="needs TTC"):
        reward(TTCReward(), *crafted())


def test_acc_reward_terms():
    td, next_td = crafted(threshold=4.0)
    acc = ACCReward(**PAPER_ENV)
    traffic = next_td["traffic"]
    assert acc.efficiency(traffic).item() == 1.0  # 60 s <= 83.3 s
    # step 0: ttc 1 <= 4 -> log(1/4); step 1: ttc 2 <= 4 -> log(2/4); averaged over 2 steps
    safety = (math.log(1 / 4) + math.log(2 / 4)) / 2
    assert acc.safety(td["ttc", "threshold"], traffic).item() == pytest.approx(safety)
    comfort = -((2.0**2 + 4.0**2) / 2) / 27.04
    assert acc.comfort(traffic).item() == pytest.approx(comfort)
    assert reward(acc, td, next_td) == pytest.approx(1.0 + safety + comfort, rel=1e-5)
    assert reward(ACCReward(beta=(2, 0, 0), **PAPER_ENV), td, next_td) == pytest.approx(2.0)


def test_ttc_threshold_reaches_the_acc_reward():
    """The TTC agent's output changes the ACC agent's reward exactly as R_s says."""
    acc = ACCReward(beta=(0, 1, 0), **PAPER_ENV)
    _, next_td = crafted()
    r = {}
    for threshold in (0.0, 1.5, 4.0, 10.0):
        td, _ = crafted(threshold=threshold)
        r[threshold] = reward(acc, td, next_td)
    assert r[0.0] == 0.0  # no vehicle has 0 <= TTC <= 0
    assert r[1.5] == pytest.approx(math.log(1 / 1.5) / 2)  # only ttc = 1 qualifies
    assert r[4.0] == pytest.approx((math.log(1 / 4) + math.log(2 / 4)) / 2)
    assert r[10.0] == pytest.approx((math.log(1 / 10) + math.log(5 / 10) + math.log(2 / 10)) / 2)


def test_comfort_bound_scales_with_the_interval():
    assert ACCReward(**PAPER_ENV).jerk_bound == pytest.approx(27.04)
    assert ACCReward(decision_interval=2.0, accel_bound=2.6).jerk_bound == pytest.approx(27.04 / 4)


def test_transforms_read_the_interval_from_their_env():
    env = TransformedEnv(
        SumoHighwayEnv("onramp", seed=0, decision_interval=2.0, episode_length=4.0),
        Compose(ACCReward(), ZhuReward(reward_key=("zhu", "reward"))),
    )
    try:
        assert [t.jerk_bound for t in env.transform] == [pytest.approx(27.04 / 4)] * 2
    finally:
        env.close()
    with pytest.raises(ValueError, match="disagrees with its env's decision_interval=2.0"):
        mismatched = TransformedEnv(SumoHighwayEnv("onramp", decision_interval=2.0), ACCReward(decision_interval=1.0))
        try:
            _ = mismatched.transform.jerk_bound
        finally:
            mismatched.close()
    with pytest.raises(ValueError, match="no env to read decision_interval, accel_bound"):
        _ = ACCReward().jerk_bound


def test_zhu_reward_over_equipped_vehicles():
    td, next_td = crafted()
    # equipped slot 0: step 0 ttc 1 <= 4 -> log(1/4), headway 15/10 = 1.5 s; step 1 no leader
    f_ttc = math.log(1 / 4) / 2
    f_e = lognormal_pdf(torch.tensor(1.5)).item() / 2
    f_jerk = -(2.0**2) / 27.04
    without = reward(ZhuReward(collision_penalty=0, **PAPER_ENV), td, next_td)
    assert without == pytest.approx(f_ttc + f_e + f_jerk, rel=1e-5)
    # Zhu's -100 for the one collision an equipped vehicle caused, over its 2 vehicle-sub-steps
    assert reward(ZhuReward(**PAPER_ENV), td, next_td) == pytest.approx(without - 100 / 2, rel=1e-5)
    assert ("traffic", "equipped_collisions") not in ZhuReward(collision_penalty=0).in_keys
    with pytest.raises(ValueError, match="collision_penalty must be >= 0"):
        ZhuReward(collision_penalty=-1)


def test_lognormal_pdf_matches_the_formula():
    x = 2.0
    mu, sigma = 0.422618, 0.43659
    expected = math.exp(-((math.log(x) - mu) ** 2) / (2 * sigma**2)) / (x * sigma * math.sqrt(2 * math.pi))
    assert lognormal_pdf(torch.tensor(x)).item() == pytest.approx(expected)
    assert lognormal_pdf(torch.tensor([0.0, INF])).tolist() == [0.0, 0.0]


def test_bad_weights_are_rejected():
    with pytest.raises(ValueError, match="alpha"):
        TTCReward(alpha=(1, 2))
    with pytest.raises(ValueError, match="decision_interval"):
        ACCReward(decision_interval=0)
    with pytest.raises(ValueError, match="ttc_threshold"):
        ZhuReward(ttc_threshold=0)


def test_rewards_in_a_transformed_env():
    env = TransformedEnv(
        SumoHighwayEnv("onramp", seed=0, episode_length=10.0, max_vehicles=300),
        Compose(TTCReward(), ACCReward(), ZhuReward(reward_key=("zhu", "reward"))),
    )
    try:
        check_env_specs(env)
        td = env.rollout(10)
    finally:
        env.close()
    for key in (("next", "ttc", "reward"), ("next", "acc", "reward"), ("next", "zhu", "reward")):
        assert td[key].shape == (10, 1) and torch.isfinite(td[key]).all()


def test_rewards_over_a_parallel_env_are_the_serial_envs_rewards():
    """The transforms read their env's interval and bounds through a ParallelEnv too: on or
    under it, each worker's rewards are those of the same env run alone on its seed."""
    make = functools.partial(SumoHighwayEnv, "onramp", episode_length=10.0, max_vehicles=300)

    def actions(td):  # a fixed 13 m gap and TTC* of 3 s, whatever the batch
        td.set(("acc", "action"), torch.full(td.shape, 6, dtype=torch.int64))
        td.set(("ttc", "action"), torch.full(td.shape, 6, dtype=torch.int64))
        return td

    alone, seed = [], 3
    for _ in range(2):  # the seeds a ParallelEnv seeded with 3 gives its two workers
        env = TransformedEnv(make(), Compose(TTCReward(), ACCReward()))
        try:
            next_seed = env.set_seed(seed)
            alone.append(env.rollout(5, policy=actions))
        finally:
            env.close()
        seed = next_seed
    for env in (
        TransformedEnv(ParallelEnv(2, make), Compose(TTCReward(), ACCReward())),
        ParallelEnv(2, lambda: TransformedEnv(make(), Compose(TTCReward(), ACCReward()))),
    ):
        try:
            env.set_seed(3)
            td = env.rollout(5, policy=actions)
        finally:
            env.close()
        for agent in ("ttc", "acc"):
            rewards = td["next", agent, "reward"]
            assert rewards.shape == (2, 5, 1)
            expected = torch.stack([run["next", agent, "reward"] for run in alone])
            assert torch.equal(rewards, expected), agent


def test_each_reward_declares_the_traffic_it_reads():
    td, next_td = crafted(threshold=3.0)
    for transform in (TTCReward(reading="instantaneous"), ACCReward(**PAPER_ENV), ZhuReward(**PAPER_ENV)):
        read = [key for _, key in transform.in_keys]
        assert all(key in next_td["traffic"].keys() for key in read), type(transform).__name__
        for key in read:  # each declared entry is one the reward really needs
            with pytest.raises(KeyError):
                transform._step(td, next_td.exclude(("traffic", key)))
    assert ("traffic", "vehicle") in TTCReward(reading="event").in_keys  # the per-event readings follow vehicles


def test_a_reward_after_the_traffic_summary_fails_when_the_specs_are_built():
    base = SumoHighwayEnv("onramp", seed=0, episode_length=5)
    try:
        env = TransformedEnv(base, Compose(TrafficSummary(), TTCReward()))
        with pytest.raises(KeyError, match="put it before TrafficSummary"):
            env.observation_spec  # noqa: B018 (building the specs is the check)
    finally:
        base.close()


def test_the_reward_thresholds_the_measure_it_is_given():
    """A measure that warns above its threshold flips what counts as a detection."""
    above = SafetyMeasure(
        "a measure warning above", "time_to_collision", "M", "s",
        warns_below=False, undefined=-1.0, grid_low=0.0, grid_step=0.5, grid_size=21, is_time=True,
    )  # fmt: skip
    td, next_td = crafted(threshold=3.0)
    # valid samples (value, near): (1, F) ok; (5, T) TP; (inf, T) TP; (2, F) ok -> FP 0, FN 0
    flipped = reward(TTCReward(alpha=(1, 2, 0), reading="instantaneous", measure=above), td, next_td)
    assert flipped == 0.0
    assert reward(TTCReward(alpha=(1, 2, 0), reading="instantaneous"), td, next_td) == pytest.approx(-6.0)
    with pytest.raises(ValueError, match="measure must be one of time_to_collision, drac.*got 'ttc'"):
        TTCReward(measure="ttc")
    assert TTCReward(measure="drac").measure.symbol == "DRAC"  # the registered measures, by name


def test_the_segment_delay_reading_of_r_e_sees_the_ramp_queue():
    td, next_td = crafted(threshold=3.0)
    traffic = next_td["traffic"]
    traffic["segment_delay"] = torch.tensor([40.0])  # a ramp queue: every vehicle's delay counted
    traffic["congested_delay"] = torch.tensor([33.3])
    mainline, delay = ACCReward(efficiency="mainline_speed", **PAPER_ENV), ACCReward(**PAPER_ENV)
    assert mainline.efficiency(traffic).item() == 1.0  # the mainline flows: 60 s <= 83.3 s
    assert delay.efficiency(traffic).item() == -1.0
    assert ("traffic", "segment_delay") in delay.in_keys and ("traffic", "travel_time") not in delay.in_keys
    with pytest.raises(ValueError, match="efficiency must be one of mainline_speed, segment_delay"):
        ACCReward(efficiency="mean_speed")
