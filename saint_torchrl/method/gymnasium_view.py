"""A Gymnasium view of the env: ``gymnasium.make("saint_torchrl/OnRamp-v0")``.

A thin adapter over the same TorchRL env (``SumoHighwayEnv`` with one of the package's
reward transforms and ``TrafficSummary``), so the simulation, the measurements and the
rewards are the ones TorchRL users get. Importing ``saint_torchrl`` registers
``saint_torchrl/OnRamp-v0``, ``saint_torchrl/OffRamp-v0`` and ``saint_torchrl/Roundabout-v0``; ``gymnasium.make`` passes
its keyword arguments to :class:`SaintGymEnv` (and from there to ``SumoHighwayEnv``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.render_modes import RENDER_MODES, available_render_modes
from saint_torchrl.environment.traffic import DECISION_KEYS, OBSERVATION_SIZE, TrafficSummary
from saint_torchrl.method.cost import COST_KEY, CostSettings, SafetyCost
from saint_torchrl.method.gymnasium_registry import GYM_IDS, register_gymnasium_envs  # re-exported (torch-free)
from saint_torchrl.method.rewards import ACCReward, TTCReward, ZhuReward

__all__ = ["GYM_IDS", "REWARDS", "SaintGymEnv", "register_gymnasium_envs"]

# reward name -> (the transform that writes it, the key it writes)
REWARDS = {
    "acc": (lambda: ACCReward(), ("acc", "reward")),  # SAINT-ACC's R_ACC, TTC* from the action
    "ttc": (lambda: TTCReward(), ("ttc", "reward")),  # SAINT-ACC's R_TTC (default reading)
    "zhu": (lambda: ZhuReward(), ("acc", "reward")),  # Zhu et al. (2020), TTC* fixed at 4 s
}


class SaintGymEnv(gymnasium.Env):
    """``SumoHighwayEnv`` as a ``gymnasium.Env``: one step is one decision.

    Args:
        scenario: ``"onramp"``, ``"offramp"``, ``"roundabout"`` or a
            :class:`~saint_torchrl.environment.scenarios.Scenario`.
        reward: ``"acc"`` (SAINT-ACC's ACC reward, with the TTC* of the action's ``ttc``),
            ``"ttc"`` (SAINT-ACC's R_TTC) or ``"zhu"``.
        flat_actions: present the two actions as ``MultiDiscrete([25, 21])`` (gap, TTC*)
            instead of ``Dict(acc=Discrete(25), ttc=Discrete(21))``, for libraries that need
            a flat space (Stable-Baselines3).
        render_mode: ``None``, ``"rgb_array"`` (:meth:`render` returns a top-down
            ``[H, W, 3]`` uint8 frame drawn in numpy, equipped vehicles red: no display, no
            X server), ``"human"`` (sumo-gui's window on ``$DISPLAY``; without one,
            construction fails at once with
            :class:`~saint_torchrl.environment.sumo.display.DisplayUnavailable`, naming the
            fix) or ``"sumo_gui_rgb_array"`` (sumo-gui's own view as frames, on an Xvfb of
            the env's own): ``SumoHighwayEnv``'s modes
            (:mod:`~saint_torchrl.environment.render_modes`).
        cost: the decision's cost (:class:`~saint_torchrl.method.cost.SafetyCost`), in ``info["cost"]``
            as Safety-Gymnasium's Gymnasium wrapper puts it.
        **env_kwargs: passed to :class:`~saint_torchrl.environment.highway.SumoHighwayEnv`
            (``penetration_rate``, ``merge_inflow``, ``seed``, ...; ``seed`` is the base
            seed until ``reset(seed=...)`` sets another).

    Observations are the 13 features; ``info`` holds the decision's traffic scalars
    (``near_collisions``, ``collisions``, ``mean_speed``, ...) and its ``cost``. Episodes end truncated
    (a 7-minute horizon), never terminated. ``metadata["render_modes"]`` lists the modes
    this machine can render (``"rgb_array"`` always; the sumo-gui ones where it has a
    display, or Xvfb), so Gymnasium's ``check_env`` tries those.

    Examples:
        >>> import gymnasium
        >>> import saint_torchrl  # registers the ids
        >>> env = gymnasium.make("saint_torchrl/OnRamp-v0", episode_length=5.0)
        >>> observation, info = env.reset(seed=3)
        >>> observation.shape
        (13,)
        >>> observation, reward, terminated, truncated, info = env.step({"acc": 9, "ttc": 8})
        >>> sorted(info)[:3], info["cost"] >= 0
        (['arrivals', 'collisions', 'congested_delay'], True)
        >>> env.close()
    """

    # every mode; an instance lists those this machine can render (available_render_modes)
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}  # a frame per decision (1 s): 10x real time

    def __init__(
        self,
        scenario: Any = "onramp",
        *,
        reward: str = "acc",
        flat_actions: bool = False,
        render_mode: str | None = None,
        cost: CostSettings = CostSettings(),
        **env_kwargs,
    ):
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {reward!r}")
        make_reward, self._reward_key = REWARDS[reward]
        # checks every argument (a sumo-gui mode without a display included); starts no SUMO
        self._base = SumoHighwayEnv(scenario, render_mode=render_mode, **env_kwargs)
        self.metadata = {**type(self).metadata, "render_modes": available_render_modes()}
        self._env = TransformedEnv(self._base, Compose(make_reward(), SafetyCost.from_settings(cost), TrafficSummary()))
        self.render_mode = render_mode
        self.flat_actions = bool(flat_actions)
        if self.flat_actions:
            self.action_space = spaces.MultiDiscrete([GAP_ACTIONS, TTC_ACTIONS])
        else:
            self.action_space = spaces.Dict({"acc": spaces.Discrete(GAP_ACTIONS), "ttc": spaces.Discrete(TTC_ACTIONS)})
        # the features are normalised (saint_torchrl.environment.traffic): all lie in [0, 1.5]
        # but the minimum gap, which an overlap makes negative (at most a car length, -0.2)
        self.observation_space = spaces.Box(-1.0, 2.0, (OBSERVATION_SIZE,), np.float32)
        self._td: TensorDict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._base.set_seed(int(seed))  # the seed's first episode, as a new env would draw
        td = self._env.reset()
        self._td = td.select("observation")
        return td["observation"].numpy(), {}

    def step(self, action):
        if self._td is None:
            raise RuntimeError("step() before reset(): call env.reset() first")
        acc, ttc = (action[0], action[1]) if self.flat_actions else (action["acc"], action["ttc"])
        td = self._td.clone(False)  # the last observation, with this decision's actions
        td.set(("acc", "action"), torch.as_tensor(int(acc)))
        td.set(("ttc", "action"), torch.as_tensor(int(ttc)))
        out = self._env.step(td)
        nxt = out.get("next")
        self._td = nxt.select("observation")  # what the next decision starts from
        info = {key: float(nxt["traffic", key]) for key in DECISION_KEYS}
        info[COST_KEY] = float(nxt[COST_KEY])  # Safety-Gymnasium's Gymnasium wrapper: info["cost"]
        reward = float(nxt.get(self._reward_key))
        return nxt["observation"].numpy(), reward, bool(nxt["terminated"]), bool(nxt["truncated"]), info

    def render(self) -> np.ndarray | None:
        """The frame of ``render_mode`` at the last decision's end (``SumoHighwayEnv.render``; None for ``"human"``)."""
        return self._base.render()

    def close(self) -> None:
        self._env.close(raise_if_closed=False)
