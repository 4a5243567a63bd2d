"""``SaintParallelEnv``: the multi-agent env (with a per-agent reward) as a PettingZoo ``ParallelEnv``.

Needs ``pettingzoo`` (``pip install pettingzoo``; the ``pettingzoo`` and ``dev`` extras bring it).
Agents are named by slot, ``agent_0`` .. ``agent_{N-1}``: ``possible_agents`` never changes,
``agents`` are the slots whose vehicle is in the network, and a slot whose vehicle left is never
back (the env never reuses a slot within an episode). PettingZoo's loop ends when ``agents`` is
empty, so while no equipped vehicle is on the road the view steps the simulation on by itself
(in :meth:`~SaintParallelEnv.reset` and :meth:`~SaintParallelEnv.step`) until one enters or the
episode ends: it does not end an episode the env goes on with.

What an agent gets at a step: its observation (zero once its vehicle has left), its reward, and
``terminated`` (its vehicle left) or ``truncated`` (the episode's end); ``infos[agent]`` holds
``vehicle``, its serial (the TorchRL env's ``vehicle_name`` gives SUMO's id). ``reset`` returns
an observation for every possible agent (zeros for those without a vehicle), as
``PettingZooWrapper`` reads them; wrapped back with ``PettingZooWrapper(use_mask=True,
done_on_any=False)`` it gives the native group's traffic (tested).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import step_mdp

from saint_torchrl.environment.actions import GAP_ACTIONS
from saint_torchrl.environment.agent_features import AGENT_OBSERVATION_SIZE
from saint_torchrl.environment.multi_agent import AGENTS, MultiAgentHighwayEnv

try:
    import gymnasium
    from pettingzoo import ParallelEnv
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError(
        "saint_torchrl.method.pettingzoo_view needs pettingzoo: pip install pettingzoo "
        "(or the package's 'pettingzoo' extra)"
    ) from error

__all__ = ["SaintParallelEnv"]


class SaintParallelEnv(ParallelEnv):
    """A :class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv` with a per-agent reward, as PettingZoo's.

    Args:
        env: the TorchRL env: a ``MultiAgentHighwayEnv`` under a per-agent reward transform
            (:class:`~saint_torchrl.method.agent_rewards.AgentACCReward` or
            :class:`~saint_torchrl.method.agent_rewards.AgentZhuReward`), ``("agents", "reward")``.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
        >>> from saint_torchrl.method.agent_rewards import AgentACCReward
        >>> base = MultiAgentHighwayEnv("onramp", max_agents=32, penetration_rate=0.4, seed=1, episode_length=10)
        >>> env = SaintParallelEnv(TransformedEnv(base, AgentACCReward()))
        >>> observations, infos = env.reset(seed=1)
        >>> len(env.possible_agents), len(env.agents) > 0
        (32, True)
        >>> observations, rewards, terminated, truncated, infos = env.step({agent: 9 for agent in env.agents})
        >>> env.close()
    """

    metadata = {"name": "saint_torchrl_highway_v0", "render_modes": []}

    def __init__(self, env: EnvBase):
        base = env
        while isinstance(base, TransformedEnv):
            base = base.base_env
        if not isinstance(base, MultiAgentHighwayEnv):
            raise ValueError(f"env must be a MultiAgentHighwayEnv (under transforms), got {type(base).__name__}")
        if (AGENTS, "reward") not in env.full_reward_spec.keys(True, True):
            raise ValueError(
                "env has no ('agents', 'reward'): put a per-agent reward transform on it "
                "(saint_torchrl.method.agent_rewards.AgentACCReward or AgentZhuReward)"
            )
        self.env = env
        self.max_agents = base.max_agents
        self.possible_agents = [f"agent_{slot}" for slot in range(self.max_agents)]
        self._names = set(self.possible_agents)
        self.agents: list[str] = []
        self._td: TensorDictBase | None = None

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return gymnasium.spaces.Box(-np.inf, np.inf, (AGENT_OBSERVATION_SIZE,), np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return gymnasium.spaces.Discrete(GAP_ACTIONS)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode (``seed``: the env's base seed from now on); stepped on until an agent is on the road."""
        if seed is not None:
            self.env.set_seed(int(seed))
        td = self.env.reset()
        entered: set[int] = set()
        td = self._until_someone(td, entered)
        self._td = td
        self.agents = self._alive(td)
        zeros = np.zeros(AGENT_OBSERVATION_SIZE, np.float32)
        observations = {agent: zeros.copy() for agent in self.possible_agents}
        observations.update(self._observations(td, self._slots(self.agents)))
        return observations, {agent: {} for agent in self.possible_agents}

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """One decision: each live agent's gap index (0..24; a live agent left out gets index 0, others are ignored)."""
        if self._td is None:
            raise RuntimeError("step() before reset(): call reset() first")
        if not self.agents:
            raise RuntimeError("the episode is over (no agent is left): call reset()")
        acting = self._slots(self.agents)
        action = torch.zeros(self.max_agents, dtype=torch.int64)
        live = set(self.agents)
        for agent, value in actions.items():
            if agent not in live:  # PettingZooWrapper sends one for every slot: ignored, as the env ignores them
                if agent not in self._names:
                    raise ValueError(f"{agent!r} is not an agent of this env (agent_0 .. agent_{self.max_agents - 1})")
                continue
            action[self._slot(agent)] = int(value)
        td = self._td.set((AGENTS, "action"), action)
        td = self.env.step(td)
        next_td = td["next"]
        agents = next_td[AGENTS]
        slots = sorted(set(acting) | set(self._slots(self._alive(next_td))))
        rewards = {self.possible_agents[s]: float(agents["reward"][s]) for s in slots}
        terminated = {self.possible_agents[s]: bool(agents["terminated"][s]) for s in slots}
        truncated = {self.possible_agents[s]: bool(agents["truncated"][s]) for s in slots}
        observations = self._observations(next_td, slots)
        td = step_mdp(td, exclude_action=False)
        if not bool(next_td["done"]) and not self._alive(next_td):  # an empty road: on to the next vehicle
            entered: set[int] = set()
            td = self._until_someone(td, entered)
            for slot in sorted(entered):  # no reward yet: they chose no gap of the intervals they entered in
                name = self.possible_agents[slot]
                rewards[name] = 0.0
                terminated[name] = bool(td[AGENTS, "terminated"][slot])
                truncated[name] = bool(td[AGENTS, "truncated"][slot])
            observations.update(self._observations(td, sorted(entered)))
        self._td = td
        done = bool(td["done"])
        self.agents = [] if done else self._alive(td)
        infos = {name: {"vehicle": int(self._td[AGENTS, "vehicle"][self._slot(name)])} for name in observations}
        return observations, rewards, terminated, truncated, infos

    def _until_someone(self, td: TensorDictBase, entered: set[int]) -> TensorDictBase:
        """Steps on (every action ignored: no agent) while no agent is on the road and the episode goes on."""
        idle = torch.zeros(self.max_agents, dtype=torch.int64)
        while not bool(td["done"]) and not bool(td[AGENTS, "mask"].any()):
            td = self.env.step(td.set((AGENTS, "action"), idle))
            entered.update(np.flatnonzero(td["next", AGENTS, "mask"].numpy()).tolist())
            td = step_mdp(td, exclude_action=False)
        return td

    def _alive(self, td: TensorDictBase) -> list[str]:
        return [self.possible_agents[s] for s in np.flatnonzero(td[AGENTS, "mask"].numpy())]

    def _slot(self, agent: str) -> int:
        return int(agent.rsplit("_", 1)[1])

    def _slots(self, agents: list[str]) -> list[int]:
        return [self._slot(agent) for agent in agents]

    def _observations(self, td: TensorDictBase, slots: list[int]) -> dict:
        observation = td[AGENTS, "observation"].numpy()
        return {self.possible_agents[s]: observation[s].copy() for s in slots}

    def close(self) -> None:
        self.env.close(raise_if_closed=False)
