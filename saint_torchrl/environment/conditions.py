"""A traffic condition: the settings an episode's traffic depends on, their defaults, and which ones a scenario ignores.

A traffic condition is everything but the seed that decides an episode's traffic: the
scenario, the demand (:class:`~saint_torchrl.environment.demand.TrafficDemand`), the
human drivers' calibration and the paper's timing. :data:`TRAFFIC_SETTINGS` lists them
once, with their defaults in :data:`TRAFFIC_DEFAULTS`; ``SumoHighwayEnv`` takes them as
arguments, a training run's config (``method.runs.RunConfig``) and an evaluation run
(``reproduction.sweeps.RunSpec``) carry them, and :func:`unused_settings` is the one rule
of which of them a scenario kind's traffic does not use (a test checks that every place
agrees).
"""

from __future__ import annotations

from types import MappingProxyType

from saint_torchrl.environment.demand import TrafficDemand
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.vehicles import DEFAULT_ACC, DEFAULT_DRIVER

__all__ = [
    "DECISION_INTERVAL",
    "EPISODE_LENGTH",
    "STEP_LENGTH",
    "TRAFFIC_DEFAULTS",
    "TRAFFIC_SETTINGS",
    "UNUSED_SETTINGS",
    "unused_settings",
]

# The timing: decisions every 1 s and 7-min episodes are the paper's (section 5); the paper gives no SUMO
# step, 0.1 s is ours (docs/step_length.md). The traffic defaults are TrafficDemand's.
STEP_LENGTH = 0.1  # s
DECISION_INTERVAL = 1.0  # s
EPISODE_LENGTH = 420.0  # s, 7 min

# The settings that define a traffic condition (what experiments vary and runs record), with their defaults.
TRAFFIC_DEFAULTS: MappingProxyType[str, str | float] = MappingProxyType(
    {
        "scenario": "onramp",
        "penetration_rate": TrafficDemand.penetration_rate,
        "merge_inflow": TrafficDemand.merge_inflow,
        "exit_inflow": TrafficDemand.exit_inflow,
        "mainline_inflow": TrafficDemand.mainline_inflow,
        "entry_inflow": TrafficDemand.entry_inflow,
        "driver": DEFAULT_DRIVER,
        "acc_vehicle": DEFAULT_ACC,  # the equipped vehicle's preset (vehicles.ACC_PRESETS)
        "decision_interval": DECISION_INTERVAL,
        "episode_length": EPISODE_LENGTH,
        "step_length": STEP_LENGTH,
    }
)
TRAFFIC_SETTINGS = tuple(TRAFFIC_DEFAULTS)
# The flow settings a scenario kind's traffic does not use: they have no effect there.
UNUSED_SETTINGS = {
    "onramp": ("exit_inflow", "entry_inflow"),
    "offramp": ("merge_inflow", "entry_inflow"),
    "roundabout": ("mainline_inflow", "merge_inflow", "exit_inflow"),
}


def unused_settings(scenario: str | Scenario) -> tuple[str, ...]:
    """The settings of :data:`TRAFFIC_SETTINGS` that ``scenario``'s traffic does not use.

    Args:
        scenario: a :class:`~saint_torchrl.environment.scenarios.Scenario`, or a scenario
            kind (``"onramp"``, ``"offramp"``, ``"roundabout"``: the catalogue's names are
            their kinds). Anything else uses every setting.

    Examples:
        >>> unused_settings("roundabout")
        ('mainline_inflow', 'merge_inflow', 'exit_inflow')
    """
    kind = scenario.kind if isinstance(scenario, Scenario) else scenario
    return UNUSED_SETTINGS.get(kind, ())
