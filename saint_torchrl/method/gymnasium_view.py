"""A Gymnasium view of the env: ``gymnasium.make("saint_torchrl/OnRamp-v0")``.

A thin adapter over the same TorchRL env (``SumoHighwayEnv`` with one of the package's
reward transforms and ``TrafficSummary``), so the simulation, the measurements and the
rewards are the ones TorchRL users get. Importing ``saint_torchrl`` registers
``saint_torchrl/OnRamp-v0``, ``saint_torchrl/OffRamp-v0`` and ``saint_torchrl/Roundabout-v0``; ``gymnasium.make`` passes
its keyword arguments to :class:`SaintGymEnv` (and from there to ``SumoHighwayEnv``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.sumo.display import VirtualDisplay, check_display, find_xvfb
from saint_torchrl.environment.traffic import DECISION_KEYS, OBSERVATION_SIZE, TrafficSummary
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
        render_mode: ``None`` or ``"rgb_array"``: sumo-gui (over TraCI) and :meth:`render`
            returns its view at the last decision's end as an ``[H, W, 3]`` uint8 array
            (equipped vehicles red). Headless: where Xvfb is installed, the env draws on a
            virtual display of its own (:attr:`display`, started at the first reset, stopped
            by :meth:`close`), else on ``$DISPLAY``; with neither, construction fails at once
            with :class:`~saint_torchrl.environment.sumo.display.DisplayUnavailable`, naming
            the fix (``apt-get install xvfb``).
        **env_kwargs: passed to :class:`~saint_torchrl.environment.highway.SumoHighwayEnv`
            (``penetration_rate``, ``merge_inflow``, ``seed``, ...; ``seed`` is the base
            seed until ``reset(seed=...)`` sets another).

    Observations are the 13 features; ``info`` holds the decision's traffic scalars
    (``near_collisions``, ``collisions``, ``mean_speed``, ...). Episodes end truncated
    (a 7-minute horizon), never terminated.

    Examples:
        >>> import gymnasium
        >>> import saint_torchrl  # registers the ids
        >>> env = gymnasium.make("saint_torchrl/OnRamp-v0", episode_length=5.0)
        >>> observation, info = env.reset(seed=3)
        >>> observation.shape
        (13,)
        >>> observation, reward, terminated, truncated, info = env.step({"acc": 9, "ttc": 8})
        >>> sorted(info)[:3]
        ['arrivals', 'collisions', 'congested_delay']
        >>> env.close()
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        scenario: Any = "onramp",
        *,
        reward: str = "acc",
        flat_actions: bool = False,
        render_mode: str | None = None,
        **env_kwargs,
    ):
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {reward!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if render_mode == "rgb_array":
            if env_kwargs.get("backend", "traci") != "traci":
                raise ValueError("render_mode='rgb_array' runs sumo-gui, which needs backend='traci'")
            check_display("render_mode='rgb_array'", virtual=True)  # before any SUMO: sumo-gui would die
            env_kwargs = {**env_kwargs, "backend": "traci", "gui": True}
        make_reward, self._reward_key = REWARDS[reward]
        self._base = SumoHighwayEnv(scenario, **env_kwargs)  # checks every argument; starts no SUMO
        self._env = TransformedEnv(self._base, Compose(make_reward(), TrafficSummary()))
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
        self._frame_dir = tempfile.TemporaryDirectory(prefix="saint-frames-") if render_mode else None
        # an Xvfb of its own where there is one: no window on a desktop, the same frames on every machine
        self.display = VirtualDisplay() if render_mode and find_xvfb() else None
        self._frame: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._base.set_seed(int(seed))  # the seed's first episode, as a new env would draw
        if self.display is not None:
            self._base.simulation.display = self.display.start()  # started once (again if it died)
        td = self._env.reset()
        self._td = td.select("observation")
        self._frame = None
        return td["observation"].numpy(), {}

    def step(self, action):
        if self._td is None:
            raise RuntimeError("step() before reset(): call env.reset() first")
        acc, ttc = (action[0], action[1]) if self.flat_actions else (action["acc"], action["ttc"])
        td = self._td.clone(False)  # the last observation, with this decision's actions
        td.set(("acc", "action"), torch.as_tensor(int(acc)))
        td.set(("ttc", "action"), torch.as_tensor(int(ttc)))
        if self._frame_dir is not None:
            self._base.simulation.request_screenshot(Path(self._frame_dir.name) / "frame.png")
        out = self._env.step(td)
        self._frame = None  # read from the file on demand
        nxt = out.get("next")
        self._td = nxt.select("observation")  # what the next decision starts from
        info = {key: float(nxt["traffic", key]) for key in DECISION_KEYS}
        reward = float(nxt.get(self._reward_key))
        return nxt["observation"].numpy(), reward, bool(nxt["terminated"]), bool(nxt["truncated"]), info

    def render(self) -> np.ndarray | None:
        """sumo-gui's view at the end of the last decision (a blank frame before the first)."""
        if self._frame_dir is None:
            return None
        path = Path(self._frame_dir.name) / "frame.png"
        if self._frame is None:
            if self._td is None or not path.is_file():
                return np.full((480, 1200, 3), 255, np.uint8)
            from matplotlib.image import imread  # matplotlib comes with the recipes extra

            self._frame = (imread(path)[..., :3] * 255).round().astype(np.uint8)
        return self._frame

    def close(self) -> None:
        self._env.close(raise_if_closed=False)
        if self._frame_dir is not None:
            self._frame_dir.cleanup()
        if self.display is not None:
            self.display.stop()  # after sumo-gui has closed
