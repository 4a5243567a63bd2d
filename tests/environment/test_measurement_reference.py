"""The measurement path equals the reference implementation it replaced, on real SUMO."""

from __future__ import annotations

import pytest
import torch
from reference_measurement import reference_env

from saint_torchrl import SumoHighwayEnv


def rollout(make, **kwargs):
    env = make(**kwargs)
    try:
        torch.manual_seed(5)  # the same random actions for both
        return env.rollout(10_000)
    finally:
        env.close()


@pytest.mark.parametrize(
    "settings",
    [
        dict(scenario="onramp", penetration_rate=0.4, episode_length=90.0),
        dict(scenario="offramp", penetration_rate=0.2, episode_length=60.0, decision_interval=2.0),
    ],
)
def test_traffic_and_observation_equal_the_reference(settings):
    new = rollout(SumoHighwayEnv, seed=11, **settings)
    reference = rollout(reference_env, seed=11, **settings)
    assert new.shape == reference.shape
    assert reference["next", "traffic", "vehicles"].max() > 20  # real traffic, not an empty road
    torch.testing.assert_close(new["next", "observation"], reference["next", "observation"])
    for key, expected in reference["next", "traffic"].items():
        actual = new["next", "traffic", key]
        assert actual.dtype == expected.dtype and actual.shape == expected.shape, key
        torch.testing.assert_close(actual, expected, msg=f"traffic/{key}")
