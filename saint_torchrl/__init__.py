"""saint-torchrl: SAINT-ACC (Das & Won, ICML 2021) as a TorchRL plugin on SUMO traffic.

Three layers, each importing only the ones before it: :mod:`saint_torchrl.environment`
(SUMO, scenarios, traffic measurement, ``SumoHighwayEnv``), :mod:`saint_torchrl.method`
(reward transforms, agents, DQN training) and :mod:`saint_torchrl.reproduction` (the
paper's experiments, sweeps, statistics, figures and claims; needs the ``harness``
extra for its figures).
"""

from __future__ import annotations

from saint_torchrl.environment import (
    DRIVER_PRESETS,
    AccVehicle,
    HumanDriver,
    Scenario,
    SumoError,
    SumoHighwayEnv,
    TrafficDemand,
    TrafficSummary,
    available_scenarios,
)
from saint_torchrl.method import ACCReward, RewardTransform, TTCReward, ZhuReward, make_agents, make_env
from saint_torchrl.method.gymnasium_view import SaintGymEnv, register_gymnasium_envs

register_gymnasium_envs()  # gymnasium.make("saint_torchrl/OnRamp-v0") works after `import saint_torchrl`

__all__ = [
    "DRIVER_PRESETS",
    "ACCReward",
    "AccVehicle",
    "HumanDriver",
    "RewardTransform",
    "SaintGymEnv",
    "Scenario",
    "SumoError",
    "SumoHighwayEnv",
    "TTCReward",
    "TrafficDemand",
    "TrafficSummary",
    "ZhuReward",
    "available_scenarios",
    "make_agents",
    "make_env",
]
__version__ = "0.1.0"
