"""From one decision interval of SUMO arrays to the env's ``traffic`` and ``observation``.

``traffic`` holds raw per-(sub-step, slot) measurements for reward transforms and
metrics plus per-decision scalars; ``observation`` is the 13-feature traffic state.

The 13 features (index: meaning, unit, normalisation). "Segment" is every vehicle on a
mainline or non-mainline lane; "interval" means over all sub-steps of the decision
interval; "end" means at its last sub-step.

===  ===========================================  ======  =====================
idx  feature                                      unit    normalised by
===  ===========================================  ======  =====================
0    mean acceleration, positive part (interval)  m/s^2   max accel (2.6)
1    mean deceleration magnitude (interval)       m/s^2   max decel (4.5)
2    mean time headway of followers (interval)    s       10 s (capped at 10 s)
3    mean driver imperfection sigma (end)         --      1 (equipped: 0)
4    minimum bumper gap to a leader (end)         m       25 m (capped at 25 m)
5    mean vehicle length (end)                    m       5 m
6    mainline density (end)                       veh/km  200 veh/km/lane
7    mainline space-mean speed (end)              m/s     speed limit
8    non-mainline density (end)                   veh/km  200 veh/km/lane
9    non-mainline space-mean speed (end)          m/s     speed limit
10   ramp length (scenario constant)              m       1000 m
11   TTC* in force during the interval            s       10 s
12   commanded gap in force during the interval   m       25 m
===  ===========================================  ======  =====================

Densities are per lane: vehicles divided by the total lane length of their role.
200 veh/km/lane is about the jam density of 4-5 m vehicles at zero gap.

On a roundabout (the paper's section 4.1 and its roundabout figure) the mainline is the
ring (the circulating lanes, with the through and exit turns inside its junctions) and
the non-mainline are the entry and exit roads (with the entry turns): features 6-7 are
the ring's density and speed, 8-9 those of the arms, where queues of merging vehicles
build; feature 10 is the length of an entry road (``Scenario.ramp_length``, the road a
merging vehicle drives before it yields). ``travel_time`` is one lap of the ring
(``segment_length``) at the ring's speed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Composite, Unbounded
from torchrl.envs import Transform

from saint_torchrl.environment import measures
from saint_torchrl.environment.actions import MAX_GAP, MAX_TTC_THRESHOLD
from saint_torchrl.environment.safety import SafetyThresholds
from saint_torchrl.environment.sumo import IntervalRecord
from saint_torchrl.environment.sumo.native_measures import NativeMeasures
from saint_torchrl.environment.surrogates import SURROGATE_STEP_KEYS, SurrogateMeter, padded

__all__ = [
    "DECISION_KEYS",
    "FEATURES",
    "OBSERVATION_SIZE",
    "TRAFFIC_SCHEMA",
    "TTC_FEATURE",
    "TrafficMeter",
    "TrafficSummary",
    "threshold_of_observation",
    "traffic_spec",
    "with_threshold",
]

FEATURES = (
    "accel",
    "decel",
    "time_headway",
    "sigma",
    "min_gap",
    "length",
    "mainline_density",
    "mainline_speed",
    "non_mainline_density",
    "non_mainline_speed",
    "ramp_length",
    "ttc_threshold",
    "gap",
)
OBSERVATION_SIZE = len(FEATURES)
JAM_DENSITY = 200.0  # veh/km/lane
HEADWAY_CAP, LENGTH_SCALE, RAMP_SCALE = 10.0, 5.0, 1000.0
GAP_CAP, TTC_CAP = MAX_GAP, MAX_TTC_THRESHOLD  # the action grids' tops
TTC_FEATURE = FEATURES.index("ttc_threshold")

INF = float("inf")
# The ``traffic`` tensordict, written once: key -> (shape, dtype, fill). Shapes: "step"
# is [sub-steps, slots], "slot" is [slots], "decision" is [1]. The fill is what an
# unused slot (or a reset) holds; ``congested_travel_time`` and ``congested_delay`` are filled
# per scenario. ``travel_time`` is the segment length over the mainline's space-mean speed;
# ``segment_delay`` the mean delay to pass the segment of every vehicle on it (mainline and
# non-mainline, measures.mean_delay): R_e's two readings (method.rewards.EFFICIENCY_READINGS).
# The surrogate safety measures (docs/guide/safety.md, thresholds in ``SafetyThresholds``): DRAC and
# MDRAC (m/s^2, 0 where not closing in), time headway (s), the PET of a merge or diverge (s, at
# the changing vehicle's slot and sub-step, +inf elsewhere), TET (s) and TIT (s^2) per vehicle over
# the interval and summed, and the interval's counts of vehicle-sub-steps beyond the DRAC, MDRAC
# and hard-braking thresholds and of merges/diverges with a PET below its threshold.
TRAFFIC_SCHEMA: dict[str, tuple[str, torch.dtype, float | bool]] = {
    "time_to_collision": ("step", torch.float32, INF),
    "near_collision": ("step", torch.bool, False),
    "valid": ("step", torch.bool, False),
    "mainline": ("step", torch.bool, False),
    "speed": ("step", torch.float32, 0.0),
    "accel": ("step", torch.float32, 0.0),
    "gap": ("step", torch.float32, INF),
    "leader_speed": ("step", torch.float32, 0.0),
    "drac": ("step", torch.float32, 0.0),
    "mdrac": ("step", torch.float32, 0.0),
    "time_headway": ("step", torch.float32, INF),
    "post_encroachment_time": ("step", torch.float32, INF),
    "equipped": ("slot", torch.bool, False),
    "vehicle": ("slot", torch.int64, -1),
    "jerk": ("slot", torch.float32, 0.0),
    "jerk_valid": ("slot", torch.bool, False),
    "tet": ("slot", torch.float32, 0.0),
    "tit": ("slot", torch.float32, 0.0),
    **{
        key: ("decision", torch.int64, 0)
        for key in (
            "near_collisions",
            "collisions",
            "equipped_collisions",
            "vehicles",
            "arrivals",
            "drac_exceedances",
            "mdrac_exceedances",
            "hard_brakings",
            "pet_conflicts",
        )
    },
    **{
        key: ("decision", torch.float32, 0.0)
        for key in (
            "mean_speed",
            "mean_abs_accel",
            "mean_abs_jerk",
            "travel_time",
            "congested_travel_time",
            "segment_delay",
            "congested_delay",
            "tet_total",
            "tit_total",
        )
    },
}


def _shape(kind: str, steps: int, slots: int) -> tuple[int, ...]:
    return {"step": (steps, slots), "slot": (slots,), "decision": (1,)}[kind]


def traffic_spec(steps: int, slots: int) -> Composite:
    """The spec of ``traffic`` for ``steps`` sub-steps and ``slots`` vehicle slots."""
    return Composite(
        {
            key: Binary(shape=_shape(kind, steps, slots), dtype=dtype)
            if dtype == torch.bool
            else Unbounded(_shape(kind, steps, slots), dtype=dtype)
            for key, (kind, dtype, _) in TRAFFIC_SCHEMA.items()
        }
    )


DECISION_KEYS = tuple(key for key, (kind, _, _) in TRAFFIC_SCHEMA.items() if kind == "decision")


def _schema_keys(kind: str, dtype: torch.dtype) -> tuple[str, ...]:
    return tuple(key for key, (k, d, _) in TRAFFIC_SCHEMA.items() if k == kind and d == dtype)


# The schema's keys by shape and dtype, in schema order: the meter fills each group by
# name into one block per group, so the schema alone decides which row is which key.
STEP_FLOAT_KEYS = _schema_keys("step", torch.float32)
STEP_FLAG_KEYS = _schema_keys("step", torch.bool)
DECISION_FLOAT_KEYS = _schema_keys("decision", torch.float32)
DECISION_COUNT_KEYS = _schema_keys("decision", torch.int64)
SLOT_FLOAT_KEYS = _schema_keys("slot", torch.float32)
SLOT_FLAG_KEYS = _schema_keys("slot", torch.bool)
(SLOT_SERIAL_KEY,) = _schema_keys("slot", torch.int64)
# what the native measures write, block by block (their C++ checks it): features 0-10, the measured ones
NATIVE_ROWS = (
    STEP_FLOAT_KEYS,
    STEP_FLAG_KEYS,
    SLOT_FLOAT_KEYS,
    SLOT_FLAG_KEYS,
    DECISION_FLOAT_KEYS,
    DECISION_COUNT_KEYS,
    TTC_FEATURE,
)


def _in_order(values: dict, keys: tuple[str, ...], what: str) -> list:
    """``values`` listed in ``keys``' order; a key missing or extra is a bug, named here."""
    if len(values) != len(keys) or not all(key in values for key in keys):
        raise KeyError(f"{what}: computed {sorted(values)}, the schema has {sorted(keys)}")
    return [values[key] for key in keys]


class TrafficSummary(Transform):
    """Keeps only the per-decision scalars of ``traffic`` (counts, mean speed, ...): what learners may see.

    The per-vehicle, per-sub-step tensors (``[K, S]`` and ``[S]``, 206 KiB a decision at
    the default 512 slots) are what reward transforms read; a replay buffer or a
    pipe has no use for them. Place this transform after the rewards:
    :func:`~saint_torchrl.method.training.make_env` does unless ``keep_traffic=True``.
    The scalars (:data:`DECISION_KEYS`, 4-8 bytes each) stay for logging.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5), TrafficSummary())
        >>> sorted(env.rollout(2)["next", "traffic"].keys())[:3]
        ['arrivals', 'collisions', 'congested_delay']
        >>> env.close()
    """

    def __init__(self):
        super().__init__(in_keys=[], out_keys=[])

    def _summarize(self, tensordict: TensorDictBase) -> TensorDictBase:
        traffic = tensordict.get("traffic", None)
        if traffic is not None:
            tensordict.set("traffic", traffic.select(*DECISION_KEYS))
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._summarize(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._summarize(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if "traffic" in observation_spec.keys():
            traffic = observation_spec["traffic"]
            for key in list(traffic.keys()):
                if key not in DECISION_KEYS:
                    del traffic[key]
        return observation_spec


def threshold_of_observation(observation: torch.Tensor) -> torch.Tensor:
    """TTC* in s that an observation reports in force (feature 11), shape [...]."""
    return observation[..., TTC_FEATURE] * TTC_CAP


def with_threshold(observation: torch.Tensor, threshold: torch.Tensor) -> torch.Tensor:
    """A copy of ``observation`` with feature 11 set to ``threshold`` (s, shape [..., 1] or [...])."""
    out = observation.clone()
    out[..., TTC_FEATURE] = threshold.reshape(observation.shape[:-1]).to(out.dtype) / TTC_CAP
    return out


@dataclasses.dataclass
class TrafficMeter:
    """Turns :class:`IntervalRecord` s into tensordicts, tracking jerk across intervals.

    Args:
        decision_interval: s, for jerk.
        segment_length: m, for the travel time.
        congested_speed: m/s, the scenario's congested speed.
        speed_limit: m/s, normalises speeds.
        lane_km: (mainline, non-mainline) total lane length in km.
        ramp_length: m.
        max_accel: m/s^2, normalises feature 0.
        max_decel: m/s^2, normalises feature 1.
        near_collision_gap: m.
        thresholds: what the surrogate safety measures count against (TET's TTC, DRAC, PET, ...).
        native: measure in C++ (the native extension's, ``environment/sumo/native_measures.py``):
            the native backend's path, the same values bit for bit; else numpy.
    """

    decision_interval: float
    segment_length: float
    congested_speed: float
    speed_limit: float
    lane_km: tuple[float, float]
    ramp_length: float
    max_accel: float = 2.6
    max_decel: float = 4.5
    near_collision_gap: float = measures.NEAR_COLLISION_GAP
    thresholds: SafetyThresholds = dataclasses.field(default_factory=SafetyThresholds)
    native: bool = False

    def __post_init__(self):
        self._last_accel: np.ndarray | None = None  # [S] the previous interval's end accelerations
        self._last_serial: np.ndarray | None = None  # [S] and whose they were
        self._surrogates = SurrogateMeter(self.decision_interval, self.thresholds)
        self._native = NativeMeasures(self._native_settings(), NATIVE_ROWS) if self.native else None

    def _native_settings(self) -> dict[str, float]:
        thresholds = self.thresholds
        return dict(
            decision_interval=self.decision_interval,
            near_collision_gap=self.near_collision_gap,
            reaction_time=thresholds.reaction_time,
            ttc_exposure=thresholds.ttc_exposure,
            drac=thresholds.drac,
            mdrac=thresholds.mdrac,
            hard_braking=thresholds.hard_braking,
            pet=thresholds.pet,
            segment_length=self.segment_length,
            congested_speed=self.congested_speed,
            speed_limit=self.speed_limit,
            mainline_km=self.lane_km[0],
            non_mainline_km=self.lane_km[1],
            ramp_length=self.ramp_length,
            max_accel=self.max_accel,
            max_decel=self.max_decel,
            delay_speed_floor=measures.DELAY_SPEED_FLOOR,
            jam_density=JAM_DENSITY,
            headway_cap=HEADWAY_CAP,
            length_scale=LENGTH_SCALE,
            ramp_scale=RAMP_SCALE,
            gap_cap=GAP_CAP,
        )

    def reset(self) -> None:
        self._last_accel = self._last_serial = None
        self._surrogates.reset()
        if self._native is not None:
            self._native.reset()

    def empty(self, steps: int, slots: int) -> TensorDict:
        """The ``traffic`` of a reset: no vehicle measured yet."""
        td = TensorDict(
            {
                key: torch.full(_shape(kind, steps, slots), fill, dtype=dtype)
                for key, (kind, dtype, fill) in TRAFFIC_SCHEMA.items()
            },
            batch_size=[],
        )
        td["congested_travel_time"].fill_(self.segment_length / self.congested_speed)
        td["congested_delay"].fill_(self.segment_length / self.congested_speed - self.segment_length / self.speed_limit)
        return td

    def measure(self, record: IntervalRecord, ttc_threshold: float, gap: float) -> tuple[TensorDict, torch.Tensor]:
        """(traffic, observation) for one interval; the record may be reused afterwards.

        Written into one fresh block per shape and dtype (a few allocations), handed to torch
        without copying: by the native extension's C++ where ``native`` (the same values, bit
        for bit), else by :meth:`_measure_python`.
        """
        steps, slots = record.speed.shape
        blocks = (
            np.empty((len(STEP_FLOAT_KEYS), steps, slots), np.float32),
            np.empty((len(STEP_FLAG_KEYS), steps, slots), bool),
            np.empty((len(SLOT_FLOAT_KEYS), slots), np.float32),
            np.empty((len(SLOT_FLAG_KEYS), slots), bool),
            np.empty(slots, np.int64),
            np.empty(len(DECISION_FLOAT_KEYS), np.float32),
            np.empty(len(DECISION_COUNT_KEYS), np.int64),
            np.empty(OBSERVATION_SIZE, np.float32),
        )
        if self._native is not None:
            self._native.measure(record, blocks)
        else:
            self._measure_python(record, blocks)
        floats, flags, slot_floats, slot_flags, vehicle, decision_floats, counts, observation = blocks
        # the actions' features, in Python on both paths (their arithmetic is the caller's types')
        observation[TTC_FEATURE] = ttc_threshold / TTC_CAP
        observation[FEATURES.index("gap")] = gap / GAP_CAP
        by_key = {
            **dict(zip(STEP_FLOAT_KEYS, torch.from_numpy(floats).unbind(0))),
            **dict(zip(STEP_FLAG_KEYS, torch.from_numpy(flags).unbind(0))),
            **dict(zip(SLOT_FLOAT_KEYS, torch.from_numpy(slot_floats).unbind(0))),
            **dict(zip(SLOT_FLAG_KEYS, torch.from_numpy(slot_flags).unbind(0))),
            SLOT_SERIAL_KEY: torch.from_numpy(vehicle),
            # one array per dtype, rows in schema order, each row a [1] view
            **dict(zip(DECISION_FLOAT_KEYS, torch.from_numpy(decision_floats.reshape(-1, 1)).unbind(0))),
            **dict(zip(DECISION_COUNT_KEYS, torch.from_numpy(counts.reshape(-1, 1)).unbind(0))),
        }
        traffic = TensorDict({key: by_key[key] for key in TRAFFIC_SCHEMA}, batch_size=[])
        return traffic, torch.from_numpy(observation)

    def _measure_python(self, record: IntervalRecord, blocks: tuple[np.ndarray, ...]) -> None:
        """:meth:`measure`'s blocks with numpy, on the slots in use only (``record.used``, the first columns).

        The specification of the native path (``environment/sumo/_native/measures.cpp``).
        """
        floats, flags, slot_floats, slot_flags, vehicle, decision_floats, counts, observation = blocks
        steps, slots = record.speed.shape
        n = max(record.used, 1)
        role = record.role[:, :n]
        valid = role >= 0
        mainline = role == 0
        speed = np.where(valid, record.speed[:, :n], np.float32(0))
        accel = np.where(valid, record.accel[:, :n], np.float32(0))
        gap_m = np.where(valid, record.gap[:, :n], np.float32(np.inf))
        leader_speed = record.leader_speed[:, :n]
        ttc = measures.time_to_collision(gap_m, speed, leader_speed)
        near = measures.near_collision(gap_m, speed, leader_speed, self.near_collision_gap) & valid
        leader_speed = np.where(np.isfinite(gap_m), leader_speed, np.float32(0))
        safety = self._surrogates.measure(record, valid, mainline, speed, accel, gap_m, leader_speed, ttc)

        serial = record.serial.copy()
        end_accel = np.full(slots, np.nan, np.float32)
        end_accel[:n] = np.where(valid[-1], accel[-1], np.float32(np.nan))
        last_accel, last_serial = self._last_accel, self._last_serial
        if last_serial is None or last_accel is None:  # the first interval of an episode
            jerk_valid = np.zeros(slots, bool)
            jerk = np.zeros(slots, np.float32)
        else:
            jerk_valid = (serial >= 0) & (serial == last_serial) & np.isfinite(end_accel) & np.isfinite(last_accel)
            jerk = np.where(jerk_valid, measures.jerk(last_accel, end_accel, self.decision_interval), np.float32(0))
        self._last_accel, self._last_serial = end_accel, serial

        step_floats = dict(
            time_to_collision=ttc,
            speed=speed,
            accel=accel,
            gap=gap_m,
            leader_speed=leader_speed,
            **{key: safety[key] for key in SURROGATE_STEP_KEYS},
        )
        step_flags = dict(near_collision=near, valid=valid, mainline=mainline)
        for i, (key, values) in enumerate(zip(STEP_FLOAT_KEYS, _in_order(step_floats, STEP_FLOAT_KEYS, "step floats"))):
            floats[i, :, n:] = TRAFFIC_SCHEMA[key][2]
            floats[i, :, :n] = values
        for i, values in enumerate(_in_order(step_flags, STEP_FLAG_KEYS, "step flags")):
            flags[i, :, n:] = False
            flags[i, :, :n] = values
        per_slot_floats = dict(jerk=jerk, **{key: padded(safety[key], slots) for key in ("tet", "tit")})
        slot_floats[:] = _in_order(per_slot_floats, SLOT_FLOAT_KEYS, "slot floats")
        slot_flags[:] = _in_order(dict(equipped=record.equipped, jerk_valid=jerk_valid), SLOT_FLAG_KEYS, "slot flags")
        vehicle[:] = serial
        mainline_speed = measures.masked_mean(speed, mainline) if mainline.any() else np.float32(self.speed_limit)
        per_decision_floats = dict(
            mean_speed=measures.masked_mean(speed, valid),
            mean_abs_accel=measures.masked_mean(np.abs(accel), valid),
            mean_abs_jerk=measures.masked_mean(np.abs(jerk), jerk_valid),
            # an empty mainline flows freely: its travel time is the free-flow one
            travel_time=measures.travel_time(self.segment_length, mainline_speed),
            congested_travel_time=self.segment_length / self.congested_speed,
            # every vehicle on the segment, mainline and ramp, stopped ones included
            segment_delay=measures.mean_delay(self.segment_length, speed, valid, self.speed_limit),
            congested_delay=self.segment_length / self.congested_speed - self.segment_length / self.speed_limit,
            tet_total=safety["tet"].sum(),
            tit_total=safety["tit"].sum(),
        )
        per_decision_counts = dict(
            near_collisions=np.count_nonzero(near),
            collisions=record.collisions.sum(),
            equipped_collisions=record.equipped_collisions,
            vehicles=np.count_nonzero(valid[-1]),
            arrivals=record.arrivals.sum(),
            **{key: safety[key] for key in ("drac_exceedances", "mdrac_exceedances", "hard_brakings", "pet_conflicts")},
        )
        decision_floats[:] = np.array(
            _in_order(per_decision_floats, DECISION_FLOAT_KEYS, "decision floats"), np.float32
        )
        counts[:] = np.array(_in_order(per_decision_counts, DECISION_COUNT_KEYS, "decision counts"), np.int64)
        observation[:] = self._features(record, valid, mainline, speed, accel, gap_m, safety["time_headway"])

    def _features(self, record, valid, mainline, speed, accel, gap_m, headway) -> np.ndarray:
        """Features 0-10 (11 and 12, the actions', are :meth:`measure`'s: NaN here)."""
        end_valid, end_mainline = valid[-1], mainline[-1]
        end_non_mainline = end_valid & ~end_mainline
        has_headway = valid & np.isfinite(headway)
        headway = np.minimum(headway, np.float32(HEADWAY_CAP))
        end_gaps = gap_m[-1][end_valid]
        min_gap = end_gaps.min() if end_gaps.size else np.inf
        n = valid.shape[1]
        mainline_km, non_mainline_km = self.lane_km
        mainline_count = np.count_nonzero(end_mainline)
        non_mainline_count = np.count_nonzero(end_non_mainline)
        features = dict(
            accel=measures.masked_mean(np.maximum(accel, np.float32(0)), valid) / self.max_accel,
            decel=measures.masked_mean(np.maximum(-accel, np.float32(0)), valid) / self.max_decel,
            time_headway=measures.masked_mean(headway, has_headway) / HEADWAY_CAP,
            sigma=measures.masked_mean(record.sigma[:n], end_valid),
            min_gap=min(min_gap, GAP_CAP) / GAP_CAP,
            length=measures.masked_mean(record.length[:n], end_valid) / LENGTH_SCALE,
            mainline_density=measures.density(mainline_count, mainline_km) / JAM_DENSITY,
            mainline_speed=measures.masked_mean(speed[-1], end_mainline) / self.speed_limit,
            non_mainline_density=(
                measures.density(non_mainline_count, non_mainline_km) / JAM_DENSITY if non_mainline_km > 0 else 0.0
            ),
            non_mainline_speed=measures.masked_mean(speed[-1], end_non_mainline) / self.speed_limit,
            ramp_length=self.ramp_length / RAMP_SCALE,
            ttc_threshold=np.nan,
            gap=np.nan,
        )
        return np.array(_in_order(features, FEATURES, "observation features"), np.float32)

    def initial_observation(self, ttc_threshold: float, gap: float) -> torch.Tensor:
        """The observation of an empty road (reset)."""
        obs = torch.zeros(OBSERVATION_SIZE)
        obs[FEATURES.index("min_gap")] = 1.0
        obs[FEATURES.index("ramp_length")] = self.ramp_length / RAMP_SCALE
        obs[FEATURES.index("ttc_threshold")] = ttc_threshold / TTC_CAP
        obs[FEATURES.index("gap")] = gap / GAP_CAP
        return obs
