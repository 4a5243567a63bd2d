"""Traffic demand: the vehicle types and the per-episode route file.

Every episode gets a fresh route file drawn from the :class:`TrafficDemand` and a seed:
Poisson arrivals per source, uniform vehicle lengths, the equipped share, (off-ramp)
which mainline vehicles exit and (roundabout) which exit each entering vehicle takes. Two vehicle families are written:

* ``human_*`` (non-equipped): SUMO's Krauss model with driver imperfection, see
  :class:`HumanDriver`, its named calibrations :data:`DRIVER_PRESETS` and
  ``docs/calibration.md`` for why these values.
* ``acc_*`` (equipped): SUMO's ACC car-following model (Milanés & Shladover 2014)
  holding the gap the ACC agent commands, see :class:`AccVehicle`, its named variants
  :data:`ACC_PRESETS` and ``docs/acc_collisions.md`` for why these values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from saint_torchrl.environment.roundabout import check_turning_shares, draw_exits
from saint_torchrl.environment.scenarios import Scenario

__all__ = [
    "ACC_PRESETS",
    "CAR_FOLLOW_MODELS",
    "DEFAULT_ACC",
    "DEFAULT_DRIVER",
    "DRIVER_PRESETS",
    "LEGACY_ACC",
    "LEGACY_DRIVER",
    "LENGTH_BINS",
    "AccVehicle",
    "HumanDriver",
    "TrafficDemand",
    "write_routes",
]

# Vehicle length is uniform on [4, 5] m (paper, section 5). SUMO ties length to the
# vehicle type, so lengths are drawn from ten equal-width bins, each its own type.
LENGTH_BINS = tuple(round(4.05 + 0.1 * i, 2) for i in range(10))
HUMAN_PREFIX, ACC_PREFIX = "human_", "acc_"
# Above this a lane cannot carry the flow (SUMO's insertion capacity at 0.1 s steps is
# about 2600 veh/h/lane with these drivers); larger values are almost surely unit errors.
MAX_LANE_FLOW = 2600.0
# The Krauss family (the paper: "Krauss with driver imperfection").
CAR_FOLLOW_MODELS = ("Krauss", "KraussPS", "KraussOrig1")


@dataclasses.dataclass(frozen=True)
class HumanDriver:
    """The non-equipped driver: Krauss with driver imperfection (calibrated, see docs).

    SUMO's default Krauss driver is collision-free and free-flowing at the paper's
    inflow, so the paper's Base (many near collisions, merging breakdown) needs
    modelled imperfection. The defaults are the ``"paper-regime"`` calibration
    (``recipes/calibrate_base.py``, ``docs/calibration.md``): a 0.8 s reaction time
    (the driver updates its speed every 0.8 s instead of every 0.1 s step), a 1.3 s
    desired headway, SUMO's default dawdling (sigma 0.5), a narrower desired-speed
    spread (speedDev 0.05) and reluctant discretionary lane changing (lcSpeedGain
    0.2). On the on-ramp it flows at ~26 m/s with light merging and breaks down to
    ~15 m/s under heavy merging, with near collisions that grow with merging and
    (in the calibration runs) no real collision. The first calibration (1.5 s
    reaction time, sigma 0.7, tau 1.0) is kept as the ``"v1"`` preset: see
    :data:`DRIVER_PRESETS` and :meth:`preset`.

    Fields left ``None`` are not written, so SUMO's own default applies.

    Args:
        sigma: Krauss driver imperfection (dawdling) in [0, 1] (SUMO default 0.5).
        tau: desired time headway in s (SUMO default 1.0).
        reaction_time: SUMO ``actionStepLength`` in s: how often the driver updates.
        lc_assertive: LC2013 ``lcAssertive`` (accepts smaller gaps when > 1).
        lc_cooperative: LC2013 ``lcCooperative`` in [0, 1] (1 = fully cooperative).
        speed_dev: spread of the desired-speed factor (SUMO ``speedDev``).
        accel: m/s^2. 2.6 is the bound the paper's comfort reward assumes.
        decel: m/s^2, above the 2-3 m/s^2 comfort range so discomfort is measurable.
        emergency_decel: m/s^2.
        car_follow_model: SUMO ``carFollowModel``, one of the Krauss family
            (:data:`CAR_FOLLOW_MODELS`; the paper: "Krauss with driver imperfection").
        lc_speed_gain: LC2013 ``lcSpeedGain`` (eagerness for lane changes that gain
            speed; SUMO default 1, 0 disables them); ``None``: not written.
        lc_keep_right: LC2013 ``lcKeepRight`` (eagerness to return to the right lane;
            SUMO default 1); ``None``: not written.

    Examples:
        >>> from saint_torchrl import HumanDriver
        >>> HumanDriver() == HumanDriver.preset("paper-regime")
        True
        >>> HumanDriver.preset("v1").vtype_attributes()["actionStepLength"]
        '1.5'
        >>> HumanDriver(sigma=0.9).sigma
        0.9
    """

    sigma: float = 0.5
    tau: float = 1.3
    reaction_time: float = 0.8
    lc_assertive: float = 1.0
    lc_cooperative: float = 1.0
    speed_dev: float = 0.05
    accel: float = 2.6
    decel: float = 4.5
    emergency_decel: float = 9.0
    car_follow_model: str = "Krauss"
    lc_speed_gain: float | None = 0.2
    lc_keep_right: float | None = None

    def __post_init__(self) -> None:
        if self.car_follow_model not in CAR_FOLLOW_MODELS:
            raise ValueError(f"car_follow_model must be one of {CAR_FOLLOW_MODELS}, got {self.car_follow_model!r}")

    @classmethod
    def preset(cls, name: str) -> HumanDriver:
        """The named calibration from :data:`DRIVER_PRESETS`.

        Args:
            name: ``"paper-regime"`` (today's default) or ``"v1"`` (the first calibration).

        Raises:
            ValueError: for an unknown name, listing the allowed ones.
        """
        try:
            return DRIVER_PRESETS[name]
        except (KeyError, TypeError):
            raise ValueError(f"driver preset must be one of {sorted(DRIVER_PRESETS)}, got {name!r}") from None

    def steering_attributes(self) -> dict[str, str]:
        """Lane changing, desired speed and bounds: what the driver keeps in an equipped car."""
        optional = {"lcSpeedGain": self.lc_speed_gain, "lcKeepRight": self.lc_keep_right}
        return {
            "laneChangeModel": "LC2013",
            "lcAssertive": f"{self.lc_assertive}",
            "lcCooperative": f"{self.lc_cooperative}",
            **{key: f"{value}" for key, value in optional.items() if value is not None},
            "speedDev": f"{self.speed_dev}",
            "accel": f"{self.accel}",
            "decel": f"{self.decel}",
            "emergencyDecel": f"{self.emergency_decel}",
        }

    def vtype_attributes(self) -> dict[str, str]:
        """The ``<vType>`` attributes of the non-equipped types (``minGap`` 0 is written beside them)."""
        return {
            "carFollowModel": self.car_follow_model,
            "sigma": f"{self.sigma}",
            "tau": f"{self.tau}",
            "actionStepLength": f"{self.reaction_time}",
            **self.steering_attributes(),
        }


DEFAULT_DRIVER = "paper-regime"  # the preset HumanDriver() is
LEGACY_DRIVER = "v1"  # the driver of everything recorded before the presets existed

#: The named human-driver calibrations (``docs/calibration.md``), so that results under
#: each can be compared: ``"paper-regime"`` is the default :class:`HumanDriver`;
#: ``"v1"`` is the first calibration (1.5 s reaction time, sigma 0.7, tau 1.0, SUMO's
#: default lane changing), whose Base crashes ~120-150 times per 7-minute run at
#: 1200 veh/h merging and slows only from ~22 to ~16 m/s under merging.
DRIVER_PRESETS: Mapping[str, HumanDriver] = MappingProxyType(
    {
        "paper-regime": HumanDriver(),
        "v1": HumanDriver(
            sigma=0.7,
            tau=1.0,
            reaction_time=1.5,
            lc_assertive=1.0,
            lc_cooperative=1.0,
            speed_dev=0.1,
            accel=2.6,
            decel=4.5,
            emergency_decel=9.0,
            car_follow_model="Krauss",
            lc_speed_gain=None,
            lc_keep_right=None,
        ),
    }
)


@dataclasses.dataclass(frozen=True)
class AccVehicle:
    """The equipped vehicle: SUMO's ACC model holding the commanded bumper gap.

    The ACC agent's gap ``g`` is written as the vehicle type's ``minGap`` at each
    decision. SUMO's ACC model regulates the spacing error ``s - minGap - tau * v`` to
    zero, so a platoon at steady speed ``v`` holds a bumper gap of ``g + tau v``. With the
    default ``tau = 0.8 s`` (ISO 15622's shortest selectable time gap) the 1-25 m actions
    mean 0.84-1.8 s of time headway at 25 m/s and 1.3-13.3 s at 2 m/s; the first choice,
    0.1 s (0.14-1.1 s at 25 m/s, shorter than any real ACC offers), is the
    ``"safe-following"`` preset (``docs/time_gap.md``; SUMO rejects ``tau = 0``). The gains are
    raised from SUMO's defaults so the gap settles within ~20 s, and gap closing is slow
    so shrinking the gap does not ripple into the platoon. The driver still steers:
    lane-change parameters are the human driver's.

    The defaults are the ``"iso-time-gap"`` preset; it and ``"safe-following"`` never
    drive faster than the speed they can stop from behind their leader
    (``docs/acc_collisions.md``). Because
    SUMO computes that speed from the spacing less ``minGap``, a commanded gap that
    jumps above the current spacing makes the ACC brake at its emergency deceleration
    (9 m/s^2), and the human behind it may not stop; the gap is best opened gradually
    (about 1 m/s, ``docs/acc_collisions.md``). The equipped vehicle before the presets,
    with SUMO's own 2 m/s override, is the ``"sumo-default"`` preset (:data:`ACC_PRESETS`,
    :meth:`preset`); it writes the same route files as before the presets existed.

    Args:
        time_headway: ACC ``tau`` in s (> 0): the time gap held on top of the commanded
            gap (0.8 s, ``docs/time_gap.md``).
        control_period: SUMO ``actionStepLength`` in s (the controller's update period).
        gap_control_gains: (space, speed) gains of the gap-control mode. SUMO uses this
            mode only when the spacing error is within 0.2 m and the speed within 0.1 m/s
            of the lane's limit, but it also derives the ACC's *secure gap* from it,
            ``speed_gain / space_gain * (v - v_other) + tau * v``, the gap SUMO's
            insertion and lane-change checks require in front of an equipped vehicle.
            The ratio, 2.2 s here, is what keeps vehicles from cutting in ahead of an
            equipped one too close to brake for: a driver merging from a standstill at the
            end of the on-ramp's acceleration lane needs 76 m ahead of an ACC at 33 m/s
            (it can stop in ~64 m); at a 1 s ratio such cut-ins 38 m ahead were accepted
            and ended in collisions at 16 m/s. Behind a faster vehicle the secure gap is
            negative, which lets SUMO insert a faster vehicle on top of an equipped one
            near the lane start (SUMO's insertion check has no overlap test of its own
            then; ``docs/acc_collisions.md``).
        gap_closing_gains: (space, speed) gains of the gap-closing mode.
        collision_avoidance_gains: (space, speed) gains of the collision-avoidance mode.
        collision_avoidance_override: m/s by which SUMO's ACC model may exceed its safe
            following speed (the vType attribute ``collisionAvoidanceOverride``, SUMO
            1.15+). 0 (default) keeps the ACC within the speed it can stop from, as a
            real ACC's collision avoidance does; ``None`` leaves SUMO's default, 2 m/s,
            with which an ACC follower at a small gap drives into a leader braking hard
            (4.5 m/s^2 from 25 m/s with the 1 m gap: into the leader at 19 m/s, 2.6 m/s
            faster than it; ``tests/environment/test_acc_safety.py``).

    Examples:
        >>> from saint_torchrl.environment.demand import AccVehicle
        >>> AccVehicle() == AccVehicle.preset("iso-time-gap")
        True
        >>> AccVehicle.preset("safe-following").time_headway
        0.1
        >>> AccVehicle.preset("sumo-default").collision_avoidance_override is None
        True
        >>> AccVehicle().vtype_attributes(HumanDriver(), 10.0)["collisionAvoidanceOverride"]
        '0.0'
    """

    time_headway: float = 0.8
    control_period: float = 0.1
    gap_control_gains: tuple[float, float] = (0.45, 1.0)
    gap_closing_gains: tuple[float, float] = (0.2, 0.8)
    collision_avoidance_gains: tuple[float, float] = (0.45, 0.8)
    collision_avoidance_override: float | None = 0.0

    def __post_init__(self):
        if not self.time_headway > 0:
            raise ValueError(f"time_headway must be > 0 s (SUMO rejects tau = 0), got {self.time_headway}")
        if not self.control_period > 0:
            raise ValueError(f"control_period must be > 0 s, got {self.control_period}")
        for name in ("gap_control_gains", "gap_closing_gains", "collision_avoidance_gains"):
            gains = getattr(self, name)
            if len(gains) != 2 or not all(float(g) >= 0 for g in gains):  # NaN fails too
                raise ValueError(f"{name} must be two gains >= 0 (space, speed), got {gains!r}")
        if not self.gap_control_gains[0] > 0:  # SUMO divides by it (the secure gap)
            raise ValueError(f"gap_control_gains' space gain must be > 0, got {self.gap_control_gains[0]}")
        override = self.collision_avoidance_override
        if override is not None and not override >= 0:
            raise ValueError(f"collision_avoidance_override must be >= 0 m/s or None (SUMO's 2), got {override}")

    @classmethod
    def preset(cls, name: str) -> AccVehicle:
        """The named equipped vehicle from :data:`ACC_PRESETS`.

        Args:
            name: ``"iso-time-gap"`` (the default: tau 0.8 s, override 0), ``"safe-following"``
                (tau 0.1 s, override 0) or ``"sumo-default"`` (before the presets).

        Raises:
            ValueError: for an unknown name, listing the allowed ones.
        """
        try:
            return ACC_PRESETS[name]
        except (KeyError, TypeError):
            raise ValueError(f"acc preset must be one of {sorted(ACC_PRESETS)}, got {name!r}") from None

    def vtype_attributes(self, driver: HumanDriver, initial_gap: float) -> dict[str, str]:
        """The ``<vType>`` attributes of the equipped types (the driver steers: its lane changing)."""
        return {
            "carFollowModel": "ACC",
            "tau": f"{self.time_headway}",
            "actionStepLength": f"{self.control_period}",
            "minGap": f"{initial_gap}",
            "sigma": "0",
            "gapControlGainSpace": f"{self.gap_control_gains[0]}",
            "gapControlGainSpeed": f"{self.gap_control_gains[1]}",
            "gapClosingControlGainSpace": f"{self.gap_closing_gains[0]}",
            "gapClosingControlGainSpeed": f"{self.gap_closing_gains[1]}",
            "collisionAvoidanceGainSpace": f"{self.collision_avoidance_gains[0]}",
            "collisionAvoidanceGainSpeed": f"{self.collision_avoidance_gains[1]}",
            **(
                {}
                if self.collision_avoidance_override is None
                else {"collisionAvoidanceOverride": f"{self.collision_avoidance_override}"}
            ),
            **driver.steering_attributes(),
        }


DEFAULT_ACC = "iso-time-gap"  # the preset AccVehicle() is
LEGACY_ACC = "sumo-default"  # the equipped vehicle of everything recorded before the presets existed

#: The named equipped vehicles (``docs/acc_collisions.md``, ``docs/time_gap.md``), so that
#: results under each can be compared: ``"iso-time-gap"`` is the default :class:`AccVehicle`
#: (no collision-avoidance override, a 0.8 s time gap: ISO 15622's shortest); ``"safe-following"``
#: the same with the first choice of time gap, 0.1 s; ``"sumo-default"`` is the equipped
#: vehicle before the presets (0.1 s, SUMO's 2 m/s override), whose followers drive into
#: leaders braking hard at small gaps (60 episodes of the committed Zhu and SAINT-ACC agents,
#: three scenarios, 5-80 % penetration: 420 real collisions with an equipped collider under
#: ``"sumo-default"``, none under ``"safe-following"``). Every trained agent committed before
#: the presets ran under ``"sumo-default"``.
ACC_PRESETS: Mapping[str, AccVehicle] = MappingProxyType(
    {
        "iso-time-gap": AccVehicle(),
        "safe-following": AccVehicle(time_headway=0.1),
        "sumo-default": AccVehicle(
            time_headway=0.1,
            control_period=0.1,
            gap_control_gains=(0.45, 1.0),
            gap_closing_gains=(0.2, 0.8),
            collision_avoidance_gains=(0.45, 0.8),
            collision_avoidance_override=None,
        ),
    }
)


@dataclasses.dataclass(frozen=True)
class TrafficDemand:
    """How much traffic an episode gets, and which share of it is equipped.

    Args:
        mainline_inflow: veh/h per entry lane (paper: 1800).
        merge_inflow: veh/h entering from the on-ramp (on-ramp scenarios; the paper's
            "merging traffic density").
        exit_inflow: veh/h leaving by the off-ramp (off-ramp scenarios; the paper's
            "exiting traffic density"); exiters are drawn from all entry lanes alike.
        penetration_rate: share of vehicles equipped with the intelligent ACC, in [0, 1].
        entry_inflow: veh/h entering at each arm of a roundabout (roundabout scenarios:
            the merging traffic). 400 veh/h per arm is a busy but undersaturated
            single-lane roundabout: each entry then faces ~400 veh/h circulating, and
            the four entries saturate together at ~600 veh/h per arm, when queues
            reach back along the entry roads (Base study, ``docs/roundabout.md``).
        turning_shares: roundabouts: the probability of leaving by the 1st, 2nd, ...
            exit after the entry (with four arms: right, straight on, left; never a
            U-turn). The default sends half straight on and a quarter each way, so a
            vehicle drives half the ring on average.

    Examples:
        >>> from saint_torchrl import Scenario, TrafficDemand
        >>> TrafficDemand(entry_inflow=300.0).validate(Scenario.load("roundabout"))
        >>> TrafficDemand(turning_shares=(0.5, 0.5)).validate(Scenario.load("roundabout"))
        Traceback (most recent call last):
        ...
        ValueError: turning_shares must be 3 shares (right, straight, left) for 4 arms, got (0.5, 0.5)
    """

    mainline_inflow: float = 1800.0
    merge_inflow: float = 1200.0
    exit_inflow: float = 1000.0
    penetration_rate: float = 0.2
    entry_inflow: float = 400.0
    turning_shares: tuple[float, ...] = (0.25, 0.5, 0.25)

    def validate(self, scenario: Scenario) -> None:
        """Raises ``ValueError`` naming the parameter and its allowed range."""
        if not 0.0 <= self.penetration_rate <= 1.0 or math.isnan(self.penetration_rate):
            raise ValueError(f"penetration_rate must be in [0, 1], got {self.penetration_rate}")
        if not 0.0 < self.mainline_inflow <= MAX_LANE_FLOW:
            raise ValueError(f"mainline_inflow must be in (0, {MAX_LANE_FLOW}] veh/h/lane, got {self.mainline_inflow}")
        if not 0.0 <= self.merge_inflow <= MAX_LANE_FLOW:
            raise ValueError(f"merge_inflow must be in [0, {MAX_LANE_FLOW}] veh/h, got {self.merge_inflow}")
        if not 0.0 <= self.entry_inflow <= MAX_LANE_FLOW:  # one lane per entry
            raise ValueError(f"entry_inflow must be in [0, {MAX_LANE_FLOW}] veh/h per entry, got {self.entry_inflow}")
        if scenario.kind == "roundabout":
            check_turning_shares(self.turning_shares, len(scenario.arms))
        total = self.mainline_inflow * scenario.entry_lanes
        if scenario.kind == "offramp" and not 0.0 <= self.exit_inflow <= total:
            raise ValueError(
                f"exit_inflow must be in [0, {total:g}] veh/h (the mainline inflow of "
                f"{scenario.entry_lanes} lanes), got {self.exit_inflow}"
            )


def _arrivals(rate_per_hour: float, horizon: float, rng: np.random.Generator) -> np.ndarray:
    """Poisson arrival times (s) on [0, horizon)."""
    if rate_per_hour <= 0:
        return np.empty(0)
    mean_headway = 3600.0 / rate_per_hour
    count = int(horizon / mean_headway * 1.5) + 20
    times = np.cumsum(rng.exponential(mean_headway, size=count))
    while times[-1] < horizon:  # rare: draw more until the horizon is covered
        times = np.concatenate([times, times[-1] + np.cumsum(rng.exponential(mean_headway, count))])
    return times[times < horizon]


def _roundabout_departures(
    scenario: Scenario, demand: TrafficDemand, horizon: float, rng: np.random.Generator
) -> list[tuple[float, str, str, str, str]]:
    """One Poisson flow per arm, each vehicle's exit drawn from the turning shares."""
    departures = []
    arms = scenario.arms
    for index, (entry, _) in enumerate(arms):
        times = _arrivals(demand.entry_inflow, horizon, rng)
        exits = draw_exits(index, times.size, demand.turning_shares, len(arms), rng)
        departures += [(t, "entry", entry, arms[e][1], "0") for t, e in zip(times, exits)]
    return departures


def write_routes(
    path: str | Path,
    scenario: Scenario,
    demand: TrafficDemand,
    *,
    horizon: float,
    rng: np.random.Generator,
    driver: HumanDriver = HumanDriver(),
    acc_vehicle: AccVehicle = AccVehicle(),
    initial_gap: float = 10.0,
) -> dict[str, int]:
    """Writes one episode's route file and returns vehicle counts by stream.

    Args:
        path: the ``.rou.xml`` to write.
        scenario: where the traffic runs.
        demand: inflows and penetration rate (validated by the caller).
        horizon: seconds of departures to generate (the episode length).
        rng: the episode's generator; the same state gives the same file.
        driver: the non-equipped driver model.
        acc_vehicle: the equipped vehicle model.
        initial_gap: the equipped vehicles' gap before the first decision (m).
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    human = " ".join(f'{k}="{v}"' for k, v in driver.vtype_attributes().items())
    acc = " ".join(f'{k}="{v}"' for k, v in acc_vehicle.vtype_attributes(driver, initial_gap).items())
    for length in LENGTH_BINS:
        lines.append(f'  <vType id="{HUMAN_PREFIX}{length}" length="{length}" minGap="0" {human}/>')
        lines.append(f'  <vType id="{ACC_PREFIX}{length}" length="{length}" {acc}/>')

    # (depart, stream, origin, destination, departLane)
    departures: list[tuple[float, str, str, str, str]] = []
    if scenario.kind == "roundabout":
        departures += _roundabout_departures(scenario, demand, horizon, rng)
    mainline_lanes = 0 if scenario.kind == "roundabout" else scenario.entry_lanes  # a roundabout's arms are its sources
    for lane in range(mainline_lanes):
        times = _arrivals(demand.mainline_inflow, horizon, rng)
        if scenario.kind == "offramp":
            share = demand.exit_inflow / (demand.mainline_inflow * scenario.entry_lanes)
            exits = rng.random(times.size) < share
        else:
            exits = np.zeros(times.size, bool)
        for t, leaves in zip(times, exits):
            stream = "exit" if leaves else "main"
            destination = scenario.ramp_edge if leaves else scenario.exit_edge
            departures.append((t, stream, scenario.entry_edge, destination, str(lane)))
    if scenario.kind == "onramp":
        for t in _arrivals(demand.merge_inflow, horizon, rng):
            departures.append((t, "merge", scenario.ramp_edge, scenario.exit_edge, "best"))
    departures.sort(key=lambda d: d[0])

    equipped = rng.random(len(departures)) < demand.penetration_rate
    lengths = rng.integers(0, len(LENGTH_BINS), size=len(departures))
    counts = {"main": 0, "merge": 0, "exit": 0, "entry": 0, "equipped": int(equipped.sum())}
    for i, ((t, stream, origin, destination, lane), eq, li) in enumerate(zip(departures, equipped, lengths)):
        counts[stream] += 1
        vtype = f"{ACC_PREFIX if eq else HUMAN_PREFIX}{LENGTH_BINS[li]}"
        lines.append(
            f'  <trip id="{stream}.{i}" type="{vtype}" depart="{t:.2f}" from="{origin}" '
            f'to="{destination}" departLane="{lane}" departSpeed="max" departPos="base"/>'
        )
    lines.append("</routes>")
    Path(path).write_text("\n".join(lines) + "\n")
    return counts
