"""saint-torchrl: SAINT-ACC (Das & Won, ICML 2021) as a TorchRL plugin on SUMO traffic."""
from __future__ import annotations

from saint_torchrl.demand import AccVehicle, HumanDriver, TrafficDemand
from saint_torchrl.env import SumoHighwayEnv
from saint_torchrl.scenarios import Scenario, available_scenarios

__all__ = ["AccVehicle", "HumanDriver", "Scenario", "SumoHighwayEnv", "TrafficDemand", "available_scenarios"]
__version__ = "0.1.0"
