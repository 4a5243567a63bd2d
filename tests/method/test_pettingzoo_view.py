"""The multi-agent env's PettingZoo view: PettingZoo's own API test, and TorchRL's wrapper back to the native group."""

from __future__ import annotations

import warnings

import pytest
import torch
from torchrl.envs import PettingZooWrapper, TransformedEnv
from torchrl.envs.utils import step_mdp

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test  # noqa: E402

from saint_torchrl.environment.actions import GAP_ACTIONS  # noqa: E402
from saint_torchrl.environment.agent_features import AGENT_FEATURES  # noqa: E402
from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv  # noqa: E402
from saint_torchrl.method.agent_rewards import AgentACCReward  # noqa: E402
from saint_torchrl.method.pettingzoo_view import SaintParallelEnv  # noqa: E402

SETTINGS = dict(max_agents=40, penetration_rate=0.4, episode_length=40.0)
SPEED = AGENT_FEATURES.index("speed")


class RecordingEnv(MultiAgentHighwayEnv):
    """The multi-agent env, keeping every interval's traffic: what the two views are compared on."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.intervals: list = []

    def _step(self, tensordict):
        out = super()._step(tensordict)
        self.intervals.append(out["traffic"].clone())
        return out


def gaps_of(observation: torch.Tensor) -> torch.Tensor:
    """A deterministic gap per agent from its own observation (the same on both views)."""
    return (observation[:, SPEED] * 97.0).to(torch.int64) % GAP_ACTIONS


# Warnings of PettingZoo's test about what this env means to do: a vehicle entering at the
# episode's last step is in that step's dicts (truncated) though never in ``agents``, and slots
# never used are never terminated.
@pytest.mark.filterwarnings("ignore:Agent was given", "ignore:No agents present but not all possible_agents")
def test_the_view_passes_pettingzoos_parallel_api_test():
    view = SaintParallelEnv(TransformedEnv(MultiAgentHighwayEnv("onramp", seed=2, **SETTINGS), AgentACCReward()))
    try:
        parallel_api_test(view, num_cycles=100)
        assert len(view.possible_agents) == 40
        observations, _ = view.reset(seed=2)
        assert view.agents and set(view.agents) <= set(observations)
        seen, gone = set(), set()
        while view.agents:
            observations, rewards, terminated, truncated, infos = view.step({agent: 5 for agent in view.agents})
            assert not set(view.agents) & gone, "an agent came back"
            gone |= {agent for agent in terminated if terminated[agent] or truncated[agent]}
            seen |= set(observations)
        assert len(seen) > 5 and gone == seen
    finally:
        view.close()


def test_pettingzoo_wrapper_gives_the_native_groups_traffic():
    native = TransformedEnv(RecordingEnv("onramp", seed=6, **SETTINGS), AgentACCReward())
    try:
        td, native_rewards = native.reset(), torch.zeros(40, 1)
        while True:
            td = native.step(td.set(("agents", "action"), gaps_of(td["agents", "observation"])))
            native_rewards += td["next", "agents", "reward"]
            if bool(td["next", "done"]):
                break
            td = step_mdp(td, exclude_action=False)
        native_intervals = native.base_env.intervals
    finally:
        native.close()

    recording = RecordingEnv("onramp", seed=6, **SETTINGS)
    view = SaintParallelEnv(TransformedEnv(recording, AgentACCReward()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchRL names the PettingZoo release it was tested with
        wrapped = PettingZooWrapper(view, use_mask=True, done_on_any=False, group_map={"agents": view.possible_agents})
    try:
        recording.intervals.clear()  # the wrapper's own first reset played another episode
        td, wrapped_rewards, steps = wrapped.reset(seed=6), torch.zeros(40, 1), 0
        while True:
            td = wrapped.step(td.set(("agents", "action"), gaps_of(td["agents", "observation"])))
            wrapped_rewards += td["next", "agents", "reward"]
            steps += 1
            if bool(td["next", "done"]):
                break
            td = step_mdp(td, exclude_action=False)
    finally:
        wrapped.close()
    assert len(recording.intervals) == len(native_intervals) == 40 and steps <= 40
    for interval, (ours, theirs) in enumerate(zip(recording.intervals, native_intervals)):
        for key, expected in theirs.items():
            torch.testing.assert_close(ours[key], expected, rtol=0, atol=0, equal_nan=True, msg=f"{key} at {interval}")
    torch.testing.assert_close(wrapped_rewards, native_rewards)
    assert bool((native_rewards != 0).any())
