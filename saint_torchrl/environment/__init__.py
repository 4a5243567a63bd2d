"""The environment layer: SUMO, scenarios, demand, traffic measurement and the env.

Nothing here knows about rewards, agents or experiments (the layers above import this
one, never the reverse; ``pyproject.toml`` holds the contract that CI checks).

=============  ===================================================================
 module         job
=============  ===================================================================
 safety         the safety measure thresholded (TTC): name, warning side, unit, grid
 actions        the action contract: gap and TTC* grids, both directions, the spec
 conditions     the traffic condition's settings, defaults and timing, once
 sumo           the only package that talks to SUMO (libsumo, TraCI, native)
 scenarios      the catalogue in ``envs/``, bring-your-own networks, netconvert
 roundabout     a roundabout's arms, turning shares and the exit each vehicle takes
 demand         vehicle types, named driver presets, the per-episode route file
 measures       pure tensor measures: TTC, near collision, headway, jerk, ...
 traffic        one interval of SUMO arrays -> ``traffic`` and the 13 features
 highway        ``SumoHighwayEnv``, the TorchRL env
=============  ===================================================================
"""

from __future__ import annotations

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
from saint_torchrl.environment.demand import (
    CAR_FOLLOW_MODELS,
    DEFAULT_DRIVER,
    DRIVER_PRESETS,
    LEGACY_DRIVER,
    AccVehicle,
    HumanDriver,
    TrafficDemand,
)
from saint_torchrl.environment.highway import (
    DECISION_INTERVAL,
    EPISODE_LENGTH,
    STEP_LENGTH,
    TRAFFIC_SETTINGS,
    SumoHighwayEnv,
)
from saint_torchrl.environment.scenarios import Scenario, available_scenarios
from saint_torchrl.environment.sumo import SumoError
from saint_torchrl.environment.traffic import TrafficSummary

__all__ = [
    "CAR_FOLLOW_MODELS",
    "DECISION_INTERVAL",
    "DEFAULT_DRIVER",
    "DRIVER_PRESETS",
    "LEGACY_DRIVER",
    "EPISODE_LENGTH",
    "GAP_ACTIONS",
    "MAX_GAP",
    "MAX_TTC_THRESHOLD",
    "MIN_GAP",
    "STEP_LENGTH",
    "TRAFFIC_SETTINGS",
    "TTC_ACTIONS",
    "AccVehicle",
    "HumanDriver",
    "Scenario",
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
