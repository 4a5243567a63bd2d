"""The vehicles of the traffic: the human driver, the ACC vehicle, their calibrated presets and SUMO types.

Two vehicle families are written into every episode's route file
(:func:`~saint_torchrl.environment.demand.write_routes`), each as ten types of one length
(:data:`LENGTH_BINS`):

* ``human_*`` (non-equipped): SUMO's Krauss model with driver imperfection, see
  :class:`HumanDriver`, its named calibrations :data:`DRIVER_PRESETS` and
  ``docs/calibration.md`` for why these values.
* ``acc_*`` (equipped): SUMO's ACC car-following model (Milanés & Shladover 2014)
  holding the gap the ACC agent commands, see :class:`AccVehicle`, its named variants
  :data:`ACC_PRESETS` and ``docs/acc_collisions.md`` for why these values.

Torch-free: a config's defaults (``DEFAULT_DRIVER``, ``DEFAULT_ACC``) import it for ``--help``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType

__all__ = [
    "ACC_PREFIX",
    "ACC_PRESETS",
    "CAR_FOLLOW_MODELS",
    "DEFAULT_ACC",
    "DEFAULT_DRIVER",
    "DRIVER_PRESETS",
    "HUMAN_PREFIX",
    "LEGACY_ACC",
    "LEGACY_DRIVER",
    "LENGTH_BINS",
    "AccVehicle",
    "HumanDriver",
    "vehicle_types",
]

# Vehicle length is uniform on [4, 5] m (paper, section 5). SUMO ties length to the
# vehicle type, so lengths are drawn from ten equal-width bins, each its own type.
LENGTH_BINS = tuple(round(4.05 + 0.1 * i, 2) for i in range(10))
HUMAN_PREFIX, ACC_PREFIX = "human_", "acc_"  # a type's id: its family's prefix and its length
# The Krauss family (the paper: "Krauss with driver imperfection").
CAR_FOLLOW_MODELS = ("Krauss", "KraussPS", "KraussOrig1")


@dataclasses.dataclass(frozen=True)
class HumanDriver:
    """The non-equipped driver: Krauss with driver imperfection (calibrated, see docs).

    SUMO's default Krauss driver is collision-free and free-flowing at the paper's
    inflow, so the paper's Base (many near collisions, merging breakdown) needs
    modelled imperfection. The defaults are the ``"paper-regime"`` calibration
    (``studies/calibrate_base.py``, ``docs/calibration.md``): a 0.8 s reaction time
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
        >>> from saint_torchrl.environment.vehicles import AccVehicle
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


def vehicle_types(driver: HumanDriver, acc_vehicle: AccVehicle, initial_gap: float) -> list[str]:
    """The route file's ``<vType>`` elements: a human and an equipped type of each length in :data:`LENGTH_BINS`.

    Args:
        driver: the non-equipped driver model (it steers the equipped vehicles too).
        acc_vehicle: the equipped vehicle model.
        initial_gap: the equipped vehicles' gap before the first decision (m).

    Examples:
        >>> types = vehicle_types(HumanDriver(), AccVehicle(), 10.0)
        >>> len(types), types[1].split()[1:3]
        (20, ['id="acc_4.05"', 'length="4.05"'])
    """
    human = " ".join(f'{k}="{v}"' for k, v in driver.vtype_attributes().items())
    acc = " ".join(f'{k}="{v}"' for k, v in acc_vehicle.vtype_attributes(driver, initial_gap).items())
    lines = []
    for length in LENGTH_BINS:
        lines.append(f'  <vType id="{HUMAN_PREFIX}{length}" length="{length}" minGap="0" {human}/>')
        lines.append(f'  <vType id="{ACC_PREFIX}{length}" length="{length}" {acc}/>')
    return lines
