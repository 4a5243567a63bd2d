"""The Gymnasium view: registered ids, Gymnasium's checker, TorchRL's GymEnv round trip, SB3 training (real SUMO)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import saint_torchrl  # noqa: F401  (registers the ids)
from saint_torchrl import SaintGymEnv

SHORT = dict(episode_length=6.0)


@pytest.mark.parametrize(
    "gym_id", ["saint_torchrl/OnRamp-v0", "saint_torchrl/OffRamp-v0", "saint_torchrl/Roundabout-v0"]
)
def test_gymnasium_checker_passes(gym_id, monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)  # as on a server: the checks render "rgb_array" without one
    monkeypatch.setenv("PATH", str(tmp_path))  # and without Xvfb (SUMO's binaries come from its wheel)
    env = gymnasium.make(gym_id, **SHORT)
    try:
        check_env(env.unwrapped)  # gymnasium's defaults: the render checks too, on an env made from the spec per mode
    finally:
        env.close()


def test_an_episode_and_its_replay():
    def episode(seed):
        env = gymnasium.make("saint_torchrl/OnRamp-v0", reward="zhu", penetration_rate=0.4, **SHORT)
        try:
            observation, _ = env.reset(seed=seed)
            steps = [observation]
            for t in range(6):
                observation, reward, terminated, truncated, info = env.step({"acc": t, "ttc": 2 * t})
                steps += [observation, reward, info["near_collisions"], info["mean_speed"]]
                assert not terminated and truncated == (t == 5)
            return steps
        finally:
            env.close()

    first, again, other = episode(7), episode(7), episode(8)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))  # reset(seed) replays the episode
    assert not all(np.array_equal(a, b) for a, b in zip(first, other))


def test_rewards_by_name_and_bad_arguments():
    for name in ("acc", "ttc", "zhu"):
        env = SaintGymEnv("onramp", reward=name, **SHORT)
        try:
            env.reset(seed=1)
            assert np.isfinite(env.step({"acc": 9, "ttc": 8})[1])
        finally:
            env.close()
    with pytest.raises(ValueError, match="reward must be one of"):
        SaintGymEnv("onramp", reward="speed")
    with pytest.raises(ValueError, match="penetration_rate must be in"):
        gymnasium.make("saint_torchrl/OnRamp-v0", penetration_rate=2.0)


def test_torchrl_gymenv_round_trip():
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("saint_torchrl/OnRamp-v0", **SHORT)
    try:
        check_env_specs(env)
        assert env.rollout(3).shape == (3,)
    finally:
        env.close()


def test_stable_baselines3_trains_on_the_flat_actions(tmp_path):
    from stable_baselines3 import PPO

    env = gymnasium.make("saint_torchrl/OnRamp-v0", flat_actions=True, episode_length=60.0)
    try:
        assert env.action_space == gymnasium.spaces.MultiDiscrete([25, 21])
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
        model.learn(total_timesteps=192)
        model.save(tmp_path / "ppo")
        action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
        assert env.action_space.contains(action)
    finally:
        env.close()
