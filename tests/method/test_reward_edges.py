"""The reward terms at their edges, over batches and for every measure they take (crafted tensordicts, no SUMO).

Written against the mutants that outlived tests/method/test_rewards.py (`.ci/mutation`).
"""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from saint_torchrl.environment.safety import HARD_BRAKING
from saint_torchrl.method.rewards import (
    ACCReward,
    RewardTransform,
    TTCReward,
    ZhuReward,
    comfort_penalty,
    jerk_bound,
    log_drac_penalty,
    log_ttc_penalty,
    lognormal_pdf,
    read_threshold,
)

INF = float("inf")
PAPER_ENV = dict(decision_interval=1.0, accel_bound=2.6)


def test_log_drac_penalty_over_its_threshold_floor_and_cap():
    drac = torch.tensor([0.0, 2.0, 6.0, INF, 6.0])
    mask = torch.tensor([True, True, True, True, False])
    penalty = log_drac_penalty(drac, 3.0, mask, 0.1, 60.0)
    assert penalty.tolist() == pytest.approx([0.0, 0.0, math.log(0.5), math.log(3 / 60), 0.0])
    # DRAC* 0 is floored at 0.1: a closing vehicle at 0.2 m/s^2 costs log(0.1 / 0.2), one at 0.05 nothing
    assert log_drac_penalty(torch.tensor([0.2, 0.05]), 0.0, torch.ones(2, dtype=torch.bool), 0.1, 60.0).tolist() == (
        pytest.approx([math.log(0.5), 0.0])
    )
    # a DRAC* beyond the cap: an overlap (+inf) costs nothing rather than a positive "penalty"
    assert log_drac_penalty(torch.tensor([INF]), 100.0, torch.ones(1, dtype=torch.bool), 0.1, 60.0).item() == 0.0
    same = log_drac_penalty(drac.double(), torch.tensor(3.0, dtype=torch.float32), mask, 0.1, 60.0)
    assert same.dtype == torch.float64


def test_log_ttc_penalty_at_zero_below_one_second_and_in_float64():
    ttc = torch.tensor([0.0, 0.2, 0.5, 0.7], dtype=torch.float64)
    penalty = log_ttc_penalty(ttc, 0.6, torch.ones(4, dtype=torch.bool), 0.1)
    assert penalty.tolist() == pytest.approx([math.log(0.1 / 0.6), math.log(0.2 / 0.6), math.log(0.5 / 0.6), 0.0])
    assert penalty[1].item() == pytest.approx(math.log(0.2 / 0.6), rel=1e-12)  # TTC* not rounded to float32


def test_lognormal_pdf_below_one_second():
    x, mu, sigma = 0.5, 0.422618, 0.43659
    expected = math.exp(-((math.log(x) - mu) ** 2) / (2 * sigma**2)) / (x * sigma * math.sqrt(2 * math.pi))
    assert lognormal_pdf(torch.tensor(x)).item() == pytest.approx(expected)


def test_jerk_bound_edges():
    assert jerk_bound(3.0, 1.0) == 0.4444444444  # rounded to 10 digits
    assert jerk_bound(1.0, 0.5) == 1.0
    with pytest.raises(ValueError, match=r"^decision_interval must be > 0 s, got 0.0$"):
        jerk_bound(0.0, 2.6)
    with pytest.raises(ValueError, match=r"^accel_bound must be > 0 m/s\^2, got 0.0$"):
        jerk_bound(1.0, 0.0)


def test_comfort_penalty_per_batch_entry_and_clipped_at_minus_one():
    jerk = torch.tensor([[2.0, 4.0], [0.0, 0.0], [30.0, 30.0]])
    valid = torch.tensor([[True, True], [True, False], [True, True]])
    penalty = comfort_penalty(jerk, valid, 27.04)
    assert penalty.shape == (3, 1)
    assert penalty.flatten().tolist() == pytest.approx([-10.0 / 27.04, 0.0, -1.0])
    assert comfort_penalty(torch.tensor([6.0]), torch.tensor([True]), 27.04).item() == -1.0  # 36 / 27.04 > 1


def crafted() -> tuple[TensorDict, TensorDict]:
    """Two sub-steps, three slots (slot 2 empty); slot 0 equipped, touching its leader at sub-step 1."""
    traffic = TensorDict(
        {
            "valid": torch.tensor([[True, True, False], [True, True, False]]),
            "time_to_collision": torch.tensor([[1.0, 5.0, 0.5], [0.0, 2.0, 0.5]]),
            "drac": torch.tensor([[4.0, 0.0, 0.0], [INF, 1.0, 0.0]]),
            "accel": torch.tensor([[-9.5, -8.0, 0.0], [0.0, -9.8, 0.0]]),
            "near_collision": torch.tensor([[False, True, True], [True, False, False]]),
            "speed": torch.tensor([[10.0, 20.0, 0.0], [10.0, 20.0, 0.0]]),
            "gap": torch.tensor([[15.0, 30.0, INF], [0.0, 40.0, INF]]),
            "equipped": torch.tensor([True, False, False]),
            "jerk": torch.tensor([2.0, 4.0, 0.0]),
            "jerk_valid": torch.tensor([True, True, False]),
            "collisions": torch.tensor([1]),
            "equipped_collisions": torch.tensor([1]),
            "travel_time": torch.tensor([60.0]),
            "congested_travel_time": torch.tensor([60.0]),  # at the congested time exactly: not congested
            "segment_delay": torch.tensor([20.0]),
            "congested_delay": torch.tensor([20.0]),
        },
        batch_size=[],
    )
    return TensorDict({"ttc": {"threshold": torch.tensor([4.0])}}, []), TensorDict({"traffic": traffic}, [])


def reward(transform, td, next_td) -> torch.Tensor:
    return transform._step(td, next_td.clone()).get(transform.reward_key)


@pytest.mark.parametrize(
    "transform",
    [
        ACCReward(**PAPER_ENV),
        ACCReward(measure="drac", **PAPER_ENV),
        ZhuReward(**PAPER_ENV),
        TTCReward(reading="instantaneous"),
        TTCReward(reading="vehicle_decision"),
    ],
    ids=["acc", "acc-drac", "zhu", "ttc-instantaneous", "ttc-vehicle"],
)
def test_a_batch_of_decisions_gets_each_decisions_reward(transform):
    td, next_td = crafted()
    one = reward(transform, td, next_td)
    assert one.shape == (1,) and one.dtype == torch.float32
    batch = td.expand(2, 3).clone()
    batch["ttc", "threshold"][1] = 1.5  # the second row of decisions thresholds at 1.5 s
    batched = reward(transform, batch, next_td.expand(2, 3).clone())
    other = reward(transform, TensorDict({"ttc": {"threshold": torch.tensor([1.5])}}, []), next_td)
    assert batched.shape == (2, 3, 1)
    assert torch.allclose(batched, torch.stack([one, other]).reshape(2, 1, 1).expand(2, 3, 1))


def test_acc_reward_terms_at_their_edges():
    td, next_td = crafted()
    traffic = next_td["traffic"]
    assert ACCReward(**PAPER_ENV).efficiency(traffic).item() == 1.0
    assert ACCReward(efficiency="segment_delay", **PAPER_ENV).efficiency(traffic).item() == 1.0
    # TTC: 1 and 0 (floored at 0.1) and 2 are within TTC* 4 s
    ttc = (math.log(1 / 4) + math.log(0.1 / 4) + math.log(2 / 4)) / 2
    assert ACCReward(**PAPER_ENV).safety(td["ttc", "threshold"], traffic).item() == pytest.approx(ttc)
    # DRAC* 4: 4 (log 1) and the overlap (+inf, capped at 50) are beyond it
    drac = ACCReward(measure="drac", **PAPER_ENV).safety(td["ttc", "threshold"], traffic).item()
    assert drac == pytest.approx(math.log(4 / 50) / 2)
    assert ACCReward(measure="drac", max_drac=40.0, **PAPER_ENV).safety(td["ttc", "threshold"], traffic).item() == (
        pytest.approx(math.log(4 / 40) / 2)
    )
    defaults = ACCReward()
    assert (defaults.min_drac, defaults.max_drac, defaults.min_ttc) == (0.1, 50.0, 0.1)


def test_acc_reward_refuses_bad_settings_by_name():
    for kwargs, message in [
        (dict(min_drac=0.0), r"^min_drac and max_drac must satisfy 0 < min_drac < max_drac, got 0.0, 50.0$"),
        (dict(min_drac=5.0, max_drac=5.0), "got 5.0, 5.0"),
        (dict(min_ttc=0.0), r"^min_ttc must be > 0 s, got 0.0$"),
        (dict(beta=(1, 1)), r"^beta must be three weights, got \(1, 1\)$"),
        (dict(measure="accel"), r"^ACCReward's R_s is defined for measure time_to_collision or drac, got 'accel'$"),
        (dict(accel_bound=0.0), r"^accel_bound must be > 0 m/s\^2, got 0.0$"),
    ]:
        with pytest.raises(ValueError, match=message):
            ACCReward(**kwargs)
    assert ACCReward(accel_bound=0.5, decision_interval=1.0).jerk_bound == 1.0


def test_zhu_reward_of_one_equipped_vehicle_touching_its_leader():
    td, next_td = crafted()
    traffic = next_td["traffic"]
    traffic["valid"][0] = torch.tensor([False, True, False])  # slot 0 only at sub-step 1: gap 0 at 10 m/s
    zhu = ZhuReward(collision_penalty=0, **PAPER_ENV)
    # one equipped vehicle-sub-step: F_TTC log(0.1 / 4), F_e -1 (headway 0), F_jerk -4 / 27.04
    assert reward(zhu, td, next_td).item() == pytest.approx(math.log(0.1 / 4) - 1.0 - 4.0 / 27.04, rel=1e-5)
    traffic["gap"][1, 0] = 5.0  # headway 0.5 s: the lognormal density, not -1
    expected = math.log(0.1 / 4) + lognormal_pdf(torch.tensor(0.5)).item() - 4.0 / 27.04
    assert reward(zhu, td, next_td).item() == pytest.approx(expected, rel=1e-5)
    assert ("traffic", "equipped_collisions") in ZhuReward().in_keys
    assert ZhuReward(ttc_threshold=0.5).ttc_threshold == 0.5


def test_thresholds_of_other_measures_come_from_their_own_grid():
    td = TensorDict({"ttc": {"action": torch.tensor(2)}}, [])
    assert read_threshold(td).item() == 1.0
    assert read_threshold(td, HARD_BRAKING).item() == -9.0
    given = TensorDict({"ttc": {"threshold": torch.tensor([2.5], dtype=torch.float64)}}, [])
    assert read_threshold(given).dtype == torch.float32
    missing = r"^\"the reward needs TTC\*: write .* into the tensordict before env.step\(\)\"$"
    with pytest.raises(KeyError, match=missing):
        read_threshold(TensorDict({}, []))
    # the TTC reward thresholds hard braking on its own grid too: -9 m/s^2 warns on -9.5 and -9.8, neither
    # near a collision (2 FP), and not on the two near collisions (2 FN)
    hard = TTCReward(reading="instantaneous", measure="accel")
    _, next_td = crafted()
    counts = hard.counts(td, next_td["traffic"])
    assert (counts.false_positives.item(), counts.false_negatives.item()) == (2, 2)


def test_ttc_reward_refuses_bad_settings_by_name():
    with pytest.raises(ValueError, match=r"^reading='predictive' holds a warning for the threshold's duration"):
        TTCReward(reading="predictive", measure="drac")
    with pytest.raises(ValueError, match=r"^decision_interval must be > 0 s, got 0.0$"):
        TTCReward(reading="predictive", decision_interval=0.0)
    td, next_td = crafted()
    with pytest.raises(ValueError, match=r"^TTCReward\(reading='predictive'\) has no env to read decision_interval"):
        TTCReward(reading="predictive").counts(td, next_td["traffic"])
    with pytest.raises(KeyError, match="TTCReward\\(reading='event'\\) follows vehicles across decisions"):
        TTCReward(reading="event").counts(td, next_td["traffic"])


def test_a_ttc_reward_resets_without_a_tensordict():
    transform = TTCReward(reading="event")
    reset = TensorDict({}, [])
    assert transform._reset(None, reset) is reset and transform._state is None


class SpeedReward(RewardTransform):
    traffic_keys = ("speed",)

    def reward(self, tensordict, traffic):
        return traffic["speed"].double().mean(-1).mean(-1, keepdim=True)  # float64 on purpose


def test_a_reward_transform_writes_float32_under_its_key():
    transform = SpeedReward()
    assert transform.reward_key == "reward" and transform.out_keys == ["reward"]
    td, next_td = crafted()
    assert reward(transform, td, next_td).dtype == torch.float32
    with pytest.raises(KeyError, match=r"SpeedReward reads \('next', 'traffic'\): put it before TrafficSummary"):
        transform._step(td, TensorDict({}, []))
    with pytest.raises(NotImplementedError, match="^RewardTransform must implement reward"):
        RewardTransform().reward(td, next_td["traffic"])
