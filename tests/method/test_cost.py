"""The cost channel: TorchRL's Safety-Gymnasium convention, its sums, its errors, never negative."""

from __future__ import annotations

import gymnasium
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.data import Composite
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.libs.safety_gymnasium import _SafetyGymCostMixin
from torchrl.envs.utils import check_env_specs

import saint_torchrl  # noqa: F401 (registers the Gymnasium ids)
from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment import measures
from saint_torchrl.environment.safety import SAFETY_MEASURES, SafetyThresholds
from saint_torchrl.method.cost import CostSettings, EpisodeCost, SafetyCost
from saint_torchrl.method.training import make_env
from saint_torchrl.method.training_configs import TrainConfig


def safety_gymnasium_cost_spec():
    """The spec TorchRL's SafetyGymnasiumWrapper declares for "cost", from its own spec-building code."""

    class Declared:  # what _post_init_cost writes into: an unbatched env's observation spec
        observation_spec = Composite(shape=())

    declared = Declared()
    _SafetyGymCostMixin._post_init_cost(declared)  # pyright: ignore[reportArgumentType]
    return declared.observation_spec["cost"]


def test_the_cost_is_where_torchrls_safety_gymnasium_wrapper_puts_it():
    env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5.0), Compose(SafetyCost(), EpisodeCost()))
    try:
        assert env.observation_spec["cost"] == safety_gymnasium_cost_spec()  # same class, shape (), dtype float64
        assert "cost" not in env.full_reward_spec.keys(True)  # beside the observations, not a reward
        reset = env.reset()
        assert float(reset["cost"]) == 0.0 and float(reset["episode_cost"]) == 0.0
        td = env.rollout(4)
        cost = td["next", "cost"]
        assert cost.shape == (4,) and cost.dtype == torch.float64 and bool((cost >= 0).all())
        assert torch.equal(td["next", "episode_cost"], cost.cumsum(0))
    finally:
        env.close()


def test_the_training_env_passes_torchrls_spec_check_with_its_cost():
    env = make_env("zhu", seed=1, episode_length=4.0, cost=CostSettings(measure="drac", kind="graded"))
    try:
        check_env_specs(env)
        assert env.observation_spec["episode_cost"].dtype == torch.float64
    finally:
        env.close()
    without = make_env("zhu", episode_length=4.0, cost=None)
    assert "cost" not in without.observation_spec.keys()
    without.close()


def test_the_gymnasium_view_puts_the_cost_in_info():
    env = gymnasium.make("saint_torchrl/OnRamp-v0", episode_length=3.0, cost=CostSettings(collision_weight=0.0))
    try:
        env.reset(seed=2)
        _, _, _, _, info = env.step({"acc": 9, "ttc": 8})
        assert isinstance(info["cost"], float) and info["cost"] >= 0
    finally:
        env.close()


def test_a_bad_cost_is_one_line_naming_the_value(tmp_path):
    with pytest.raises(ValueError, match="cost.measure must be one of .* got 'jerk'"):
        SafetyCost("jerk")
    with pytest.raises(ValueError, match="cost.collision_weight must be a number >= 0, got -2.0"):
        SafetyCost(collision_weight=-2.0)
    with pytest.raises(ValueError, match="cost.kind must be one of indicator, graded; got 'area'"):
        CostSettings(kind="area").validate()
    with pytest.raises(ValueError, match="cost.threshold is needed for cost.measure='time_headway'"):
        make_env("zhu", episode_length=4.0, cost=CostSettings(measure="time_headway"))
    from saint_torchrl.method import train  # the run refuses it before any SUMO starts or its folder exists

    with pytest.raises(ValueError, match="got 'jerk'"):
        train(TrainConfig(out_dir=str(tmp_path / "run"), cost=CostSettings(measure="jerk"), logger="none"))
    assert not (tmp_path / "run").exists()


def test_the_threshold_and_step_come_from_the_env():
    thresholds = SafetyThresholds(drac=4.5)
    env = TransformedEnv(SumoHighwayEnv("onramp", episode_length=4.0, safety_thresholds=thresholds), SafetyCost("drac"))
    try:
        assert env.transform.threshold == 4.5
    finally:
        env.close()
    env = TransformedEnv(SumoHighwayEnv("onramp", episode_length=4.0), SafetyCost(kind="graded", step_length=0.2))
    with pytest.raises(ValueError, match="disagrees with its env's step_length=0.1"):
        env.observation_spec  # noqa: B018 (building the specs reads the env's step)
    env.close()
    with pytest.raises(ValueError, match="no env to read step_length from"):
        SafetyCost(kind="graded").threshold  # noqa: B018


def test_the_graded_ttc_cost_is_the_time_integrated_ttc():
    ttc = torch.tensor([[[0.5, 1.5, 3.0, float("inf")], [0.0, 1.0, 2.0, 0.2]]])  # [batch, K, S]
    valid = torch.tensor([[[True, True, True, True], [True, True, True, False]]])
    traffic = TensorDict(time_to_collision=ttc, valid=valid, collisions=torch.tensor([[0]]), batch_size=[1])
    cost = SafetyCost(kind="graded", threshold=1.5, collision_weight=0.0, step_length=0.1).cost(traffic)
    exposed, shortfall = measures.ttc_exposure(ttc, 1.5)
    assert torch.allclose(cost, (shortfall * (exposed & valid)).sum((-1, -2)).double() * 0.1)
    traffic["collisions"] = torch.tensor([[3]])
    indicator = SafetyCost(threshold=1.5, collision_weight=2.0).cost(traffic)
    assert indicator.tolist() == [3.0 + 2.0 * 3]  # 0.5, 0.0 and 1.0 s warn (0.2 s is no valid vehicle's)


values = st.floats(allow_nan=False, width=32) | st.sampled_from([float("inf"), -float("inf"), 0.0])


@settings(max_examples=60, deadline=None)
@given(
    measure=st.sampled_from(sorted(SAFETY_MEASURES)),
    kind=st.sampled_from(["indicator", "graded"]),
    threshold=st.floats(-20, 20),
    weight=st.floats(0, 100),
    readings=st.lists(values, min_size=6, max_size=6),
    flags=st.lists(st.booleans(), min_size=6, max_size=6),
    collisions=st.integers(0, 5),
)
def test_the_cost_is_never_negative_and_always_finite(measure, kind, threshold, weight, readings, flags, collisions):
    traffic = TensorDict(
        {
            measure: torch.tensor(readings, dtype=torch.float32).reshape(2, 3),
            "valid": torch.tensor(flags).reshape(2, 3),
            "collisions": torch.tensor([collisions]),
        },
        batch_size=[],
    )
    cost = SafetyCost(measure, kind=kind, threshold=threshold, collision_weight=weight, step_length=0.1).cost(traffic)
    assert cost.shape == () and torch.isfinite(cost) and float(cost) >= weight * collisions
