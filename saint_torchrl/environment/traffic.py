"""From one decision interval of SUMO arrays to the env's ``traffic`` and ``observation``.

``traffic`` holds raw per-(sub-step, slot) measurements for reward transforms and
metrics plus per-decision scalars; ``observation`` is the 13-feature traffic state.

The 13 features (index: meaning, unit, normalisation). "Segment" is every vehicle on a
mainline or non-mainline lane; "interval" means over all sub-steps of the decision
interval; "end" means at its last sub-step.

====  ===========================================  ======  =====================
 idx   feature                                     unit    normalised by
====  ===========================================  ======  =====================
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
 10    ramp length (scenario constant)              m       1000 m
 11    TTC* in force during the interval            s       10 s
 12    commanded gap in force during the interval   m       25 m
====  ===========================================  ======  =====================

Densities are per lane: vehicles divided by the total lane length of their role.
200 veh/km/lane is about the jam density of 4-5 m vehicles at zero gap.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Composite, Unbounded
from torchrl.envs import Transform

from saint_torchrl.environment import measures
from saint_torchrl.environment.actions import MAX_GAP, MAX_TTC_THRESHOLD
from saint_torchrl.environment.sumo import IntervalRecord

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
# unused slot (or a reset) holds; ``congested_travel_time`` is filled per scenario.
TRAFFIC_SCHEMA: dict[str, tuple[str, torch.dtype, float | bool]] = {
    "time_to_collision": ("step", torch.float32, INF),
    "near_collision": ("step", torch.bool, False),
    "valid": ("step", torch.bool, False),
    "mainline": ("step", torch.bool, False),
    "speed": ("step", torch.float32, 0.0),
    "accel": ("step", torch.float32, 0.0),
    "gap": ("step", torch.float32, INF),
    "leader_speed": ("step", torch.float32, 0.0),
    "equipped": ("slot", torch.bool, False),
    "vehicle": ("slot", torch.int64, -1),
    "jerk": ("slot", torch.float32, 0.0),
    "jerk_valid": ("slot", torch.bool, False),
    **{key: ("decision", torch.int64, 0) for key in ("near_collisions", "collisions", "vehicles", "arrivals")},
    **{
        key: ("decision", torch.float32, 0.0)
        for key in ("mean_speed", "mean_abs_accel", "mean_abs_jerk", "travel_time", "congested_travel_time")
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


class TrafficSummary(Transform):
    """Keeps only the per-decision scalars of ``traffic`` (counts, mean speed, ...): what learners may see.

    The per-vehicle, per-sub-step tensors (``[K, S]`` and ``[S]``, about 0.5 MB a decision
    at the default 1024 slots) are what reward transforms read; a replay buffer or a
    pipe has no use for them. Place this transform after the rewards:
    :func:`~saint_torchrl.method.training.make_env` does unless ``keep_traffic=True``.
    The scalars (:data:`DECISION_KEYS`, 4-8 bytes each) stay for logging.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5), TrafficSummary())
        >>> sorted(env.rollout(2)["next", "traffic"].keys())[:3]
        ['arrivals', 'collisions', 'congested_travel_time']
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
        max_accel, max_decel: m/s^2, normalise features 0 and 1.
        near_collision_gap: m.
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

    def __post_init__(self):
        self._last_accel: torch.Tensor | None = None
        self._last_serial: torch.Tensor | None = None

    def reset(self) -> None:
        self._last_accel = self._last_serial = None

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
        return td

    def measure(self, record: IntervalRecord, ttc_threshold: float, gap: float) -> tuple[TensorDict, torch.Tensor]:
        """(traffic, observation) for one interval; the record may be reused afterwards.

        Only the slots in use (``record.used``, the first columns) are computed on;
        the rest is padded, which keeps the per-decision work and memory traffic small.
        """
        n = max(record.used, 1)
        role = torch.from_numpy(record.role[:, :n])
        valid = role >= 0
        mainline = role == 0
        speed = torch.from_numpy(record.speed[:, :n])
        accel = torch.from_numpy(record.accel[:, :n])
        gap_m = torch.from_numpy(record.gap[:, :n])
        leader_speed = torch.from_numpy(record.leader_speed[:, :n])
        zero = torch.zeros((), dtype=speed.dtype)
        inf = torch.full((), float("inf"), dtype=speed.dtype)
        speed = torch.where(valid, speed, zero)
        accel = torch.where(valid, accel, zero)
        gap_m = torch.where(valid, gap_m, inf)
        ttc = measures.time_to_collision(gap_m, speed, leader_speed)
        near = measures.near_collision(gap_m, speed, leader_speed, self.near_collision_gap) & valid
        leader_speed = torch.where(torch.isfinite(gap_m), leader_speed, zero)

        serial = torch.from_numpy(record.serial.copy())
        end_accel = torch.full(serial.shape, float("nan"))
        end_accel[:n] = torch.where(valid[-1], accel[-1], torch.full((), float("nan")))
        last_accel, last_serial = self._last_accel, self._last_serial
        if last_serial is None or last_accel is None:  # the first interval of an episode
            jerk_valid = torch.zeros_like(serial, dtype=torch.bool)
            jerk = torch.zeros_like(end_accel)
        else:
            jerk_valid = (serial >= 0) & (serial == last_serial)
            jerk_valid &= torch.isfinite(end_accel) & torch.isfinite(last_accel)
            jerk = measures.jerk(last_accel, end_accel, self.decision_interval)
            jerk = torch.where(jerk_valid, jerk, zero)
        self._last_accel, self._last_serial = end_accel, serial

        mean_speed = measures.masked_mean(speed, valid)
        mainline_speed_interval = measures.masked_mean(speed, mainline)
        slots = record.speed.shape[1]
        per_step = {
            "time_to_collision": ttc,
            "near_collision": near,
            "valid": valid,
            "mainline": mainline,
            "speed": speed,
            "accel": accel,
            "gap": gap_m,
            "leader_speed": leader_speed,
        }
        traffic = TensorDict(
            {
                **{key: _pad(values, slots, TRAFFIC_SCHEMA[key][2]) for key, values in per_step.items()},
                "equipped": torch.from_numpy(record.equipped.copy()),
                "vehicle": serial,
                "jerk": jerk,
                "jerk_valid": jerk_valid,
                "near_collisions": near.sum().reshape(1),
                "collisions": torch.tensor([int(record.collisions.sum())]),
                "vehicles": valid[-1].sum().reshape(1),
                "arrivals": torch.tensor([int(record.arrivals.sum())]),
                "mean_speed": mean_speed.reshape(1),
                "mean_abs_accel": measures.masked_mean(accel.abs(), valid).reshape(1),
                "mean_abs_jerk": measures.masked_mean(jerk.abs(), jerk_valid).reshape(1),
                # an empty mainline flows freely: its travel time is the free-flow one
                "travel_time": measures.travel_time(
                    self.segment_length,
                    mainline_speed_interval if mainline.any() else torch.tensor(self.speed_limit),
                ).reshape(1),
                "congested_travel_time": torch.tensor([self.segment_length / self.congested_speed]),
            },
            batch_size=[],
        )
        observation = self._features(record, valid, mainline, speed, accel, gap_m, ttc_threshold, gap)
        return traffic, observation

    def _features(self, record, valid, mainline, speed, accel, gap_m, ttc_threshold, gap) -> torch.Tensor:
        end_valid, end_mainline = valid[-1], mainline[-1]
        end_non_mainline = end_valid & ~end_mainline
        headway = measures.time_headway(gap_m, speed)
        has_headway = valid & torch.isfinite(headway)
        headway = headway.clamp(max=HEADWAY_CAP)
        end_gaps = torch.where(end_valid, gap_m[-1], torch.full_like(gap_m[-1], float("inf")))
        min_gap = end_gaps.min() if end_gaps.numel() else torch.tensor(float("inf"))
        n = valid.shape[1]
        sigma = torch.from_numpy(record.sigma[:n])
        length = torch.from_numpy(record.length[:n])
        mainline_km, non_mainline_km = self.lane_km
        features = torch.stack(
            [
                measures.masked_mean(accel.clamp(min=0), valid) / self.max_accel,
                measures.masked_mean((-accel).clamp(min=0), valid) / self.max_decel,
                measures.masked_mean(headway, has_headway) / HEADWAY_CAP,
                measures.masked_mean(sigma, end_valid),
                min_gap.clamp(max=GAP_CAP) / GAP_CAP,
                measures.masked_mean(length, end_valid) / LENGTH_SCALE,
                torch.as_tensor(measures.density(end_mainline.sum(), mainline_km) / JAM_DENSITY),
                measures.masked_mean(speed[-1], end_mainline) / self.speed_limit,
                torch.as_tensor(
                    measures.density(end_non_mainline.sum(), non_mainline_km) / JAM_DENSITY
                    if non_mainline_km > 0
                    else 0.0
                ),
                measures.masked_mean(speed[-1], end_non_mainline) / self.speed_limit,
                torch.tensor(self.ramp_length / RAMP_SCALE),
                torch.tensor(ttc_threshold / TTC_CAP),
                torch.tensor(gap / GAP_CAP),
            ]
        ).to(torch.float32)
        return features

    def initial_observation(self, ttc_threshold: float, gap: float) -> torch.Tensor:
        """The observation of an empty road (reset)."""
        obs = torch.zeros(OBSERVATION_SIZE)
        obs[FEATURES.index("min_gap")] = 1.0
        obs[FEATURES.index("ramp_length")] = self.ramp_length / RAMP_SCALE
        obs[FEATURES.index("ttc_threshold")] = ttc_threshold / TTC_CAP
        obs[FEATURES.index("gap")] = gap / GAP_CAP
        return obs


def _pad(values: torch.Tensor, slots: int, fill) -> torch.Tensor:
    """[K, n] -> [K, slots], the unused slots set to ``fill``."""
    out = torch.full((values.shape[0], slots), fill, dtype=values.dtype)
    out[:, : values.shape[1]] = values
    return out
