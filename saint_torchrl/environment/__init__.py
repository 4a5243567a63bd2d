"""The environment layer: SUMO, scenarios, demand, traffic measurement and the env.

Nothing here knows about rewards, agents or experiments (the layers above import this
one, never the reverse; ``pyproject.toml`` holds the contract that CI checks).

| module | job |
|---|---|
| ``safety`` | the surrogate safety measures (TTC, DRAC, MDRAC, headway, PET, hard braking), their thresholds |
| ``actions`` | the action contract: gap and TTC* grids, both directions, the spec |
| ``conditions`` | the traffic condition's settings, defaults and timing, once |
| ``sumo`` | the only package that talks to SUMO (libsumo, TraCI, native) |
| ``networks`` | netconvert builds cached by content, the lanes of a ``.net.xml`` |
| ``scenarios`` | the catalogue in ``envs/``, bring-your-own networks |
| ``roundabout`` | a roundabout's arms, turning shares and the exit each vehicle takes |
| ``vehicles`` | the human driver, the ACC vehicle, their named presets and SUMO vehicle types |
| ``demand`` | the traffic demand (``TrafficDemand``) and the per-episode route file |
| ``measures`` | pure tensor measures: TTC, near collision, headway, jerk, ... |
| ``surrogates`` | one interval's surrogate safety measures (DRAC, MDRAC, headway, PET, TET/TIT) |
| ``traffic`` | one interval of SUMO arrays -> ``traffic`` and the 13 features |
| ``highway`` | ``SumoHighwayEnv``, the TorchRL env |
| ``agent_slots`` | the multi-agent view's slot policy: which equipped vehicle each agent slot holds |
| ``agent_features`` | what one agent observes: its vehicle's own state, the distance to the merge |
| ``multi_agent`` | ``MultiAgentHighwayEnv`` (a gap per equipped vehicle) and ``SharedGap`` |

The names below are imported from their modules when first used (PEP 562), so that
``import saint_torchrl.environment.vehicles`` (a config's defaults) does not load torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saint_torchrl._lazy import lazy_exports

if TYPE_CHECKING:  # the same names, for type checkers and import-linter; at run time see _MODULES
    from saint_torchrl.environment.actions import (
        GAP_ACTIONS,
        MAX_GAP,
        MAX_TTC_THRESHOLD,
        MIN_GAP,
        TTC_ACTIONS,
        action_of_gap,
        action_of_ttc_threshold,
        gap_of_action,
        ttc_threshold_of_action,
    )
    from saint_torchrl.environment.conditions import DECISION_INTERVAL, EPISODE_LENGTH, STEP_LENGTH, TRAFFIC_SETTINGS
    from saint_torchrl.environment.demand import TrafficDemand
    from saint_torchrl.environment.highway import SumoHighwayEnv
    from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv, SharedGap
    from saint_torchrl.environment.safety import SAFETY_MEASURES, SafetyMeasure, SafetyThresholds
    from saint_torchrl.environment.scenarios import Scenario, available_scenarios
    from saint_torchrl.environment.sumo import SumoError
    from saint_torchrl.environment.traffic import TrafficSummary
    from saint_torchrl.environment.vehicles import (
        ACC_PRESETS,
        CAR_FOLLOW_MODELS,
        DEFAULT_ACC,
        DEFAULT_DRIVER,
        DRIVER_PRESETS,
        LEGACY_ACC,
        LEGACY_DRIVER,
        AccVehicle,
        HumanDriver,
    )

__all__ = [
    "ACC_PRESETS",
    "CAR_FOLLOW_MODELS",
    "DECISION_INTERVAL",
    "DEFAULT_ACC",
    "DEFAULT_DRIVER",
    "DRIVER_PRESETS",
    "LEGACY_ACC",
    "LEGACY_DRIVER",
    "EPISODE_LENGTH",
    "GAP_ACTIONS",
    "MAX_GAP",
    "MAX_TTC_THRESHOLD",
    "MIN_GAP",
    "MultiAgentHighwayEnv",
    "SAFETY_MEASURES",
    "STEP_LENGTH",
    "TRAFFIC_SETTINGS",
    "TTC_ACTIONS",
    "AccVehicle",
    "HumanDriver",
    "SafetyMeasure",
    "SafetyThresholds",
    "Scenario",
    "SharedGap",
    "SumoError",
    "SumoHighwayEnv",
    "TrafficDemand",
    "TrafficSummary",
    "action_of_gap",
    "action_of_ttc_threshold",
    "available_scenarios",
    "gap_of_action",
    "ttc_threshold_of_action",
]

# module -> the names imported from it on first use (the TYPE_CHECKING imports above, as data)
_MODULES = {
    "saint_torchrl.environment.actions": (
        "GAP_ACTIONS",
        "MAX_GAP",
        "MAX_TTC_THRESHOLD",
        "MIN_GAP",
        "TTC_ACTIONS",
        "action_of_gap",
        "action_of_ttc_threshold",
        "gap_of_action",
        "ttc_threshold_of_action",
    ),
    "saint_torchrl.environment.conditions": ("DECISION_INTERVAL", "EPISODE_LENGTH", "STEP_LENGTH", "TRAFFIC_SETTINGS"),
    "saint_torchrl.environment.demand": ("TrafficDemand",),
    "saint_torchrl.environment.vehicles": (
        "ACC_PRESETS",
        "CAR_FOLLOW_MODELS",
        "DEFAULT_ACC",
        "DEFAULT_DRIVER",
        "DRIVER_PRESETS",
        "LEGACY_ACC",
        "LEGACY_DRIVER",
        "AccVehicle",
        "HumanDriver",
    ),
    "saint_torchrl.environment.highway": ("SumoHighwayEnv",),
    "saint_torchrl.environment.multi_agent": ("MultiAgentHighwayEnv", "SharedGap"),
    "saint_torchrl.environment.safety": ("SAFETY_MEASURES", "SafetyMeasure", "SafetyThresholds"),
    "saint_torchrl.environment.scenarios": ("Scenario", "available_scenarios"),
    "saint_torchrl.environment.sumo": ("SumoError",),
    "saint_torchrl.environment.traffic": ("TrafficSummary",),
}
_EXPORTS, __getattr__, __dir__ = lazy_exports(__name__, globals(), _MODULES)
