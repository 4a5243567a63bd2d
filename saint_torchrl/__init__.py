"""saint-torchrl: SAINT-ACC (Das & Won, ICML 2021) as a TorchRL plugin on SUMO traffic.

Three layers, each importing only the ones before it: :mod:`saint_torchrl.environment`
(SUMO, scenarios, traffic measurement, ``SumoHighwayEnv``), :mod:`saint_torchrl.method`
(reward transforms, agents, DQN training) and :mod:`saint_torchrl.reproduction` (the
paper's experiments, sweeps, statistics, figures and claims; needs the ``harness``
extra for its figures).

Every name below is imported from its module when first used (PEP 562): ``import
saint_torchrl`` itself loads neither torch nor TorchRL, only registers the Gymnasium ids.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saint_torchrl._lazy import lazy_exports
from saint_torchrl.method.gymnasium_registry import register_gymnasium_envs

if TYPE_CHECKING:  # the same names, for type checkers and import-linter; at run time see _MODULES
    from saint_torchrl.environment import (
        ACC_PRESETS,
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
    from saint_torchrl.method.gymnasium_view import SaintGymEnv

register_gymnasium_envs()  # gymnasium.make("saint_torchrl/OnRamp-v0") works after `import saint_torchrl`

__all__ = [
    "ACC_PRESETS",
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

# module -> the names imported from it on first use (the TYPE_CHECKING imports above, as data)
_MODULES = {
    "saint_torchrl.environment": (
        "ACC_PRESETS",
        "DRIVER_PRESETS",
        "AccVehicle",
        "HumanDriver",
        "Scenario",
        "SumoError",
        "SumoHighwayEnv",
        "TrafficDemand",
        "TrafficSummary",
        "available_scenarios",
    ),
    "saint_torchrl.method": ("ACCReward", "RewardTransform", "TTCReward", "ZhuReward", "make_agents", "make_env"),
    "saint_torchrl.method.gymnasium_view": ("SaintGymEnv",),
}
_EXPORTS, __getattr__, __dir__ = lazy_exports(__name__, globals(), _MODULES)
