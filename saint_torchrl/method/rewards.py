"""Reward transforms of SAINT-ACC and of the Zhu et al. (2020) baseline.

The env is reward-agnostic: it writes per-vehicle, per-sub-step measurements under
``("next", "traffic")``. These transforms turn them into each agent's reward. The ones
that need TTC* read ``("ttc", "threshold")`` (seconds) from the *time-t* tensordict,
which is where the TTC policy writes it; when it is absent (a random policy, or a
transform living inside a ``ParallelEnv`` worker, where only action-spec keys travel)
it is recomputed from ``("ttc", "action")`` with the action contract
(:mod:`saint_torchrl.environment.actions`).

What the env knows (its decision interval, the drivers' acceleration bound) the
transforms read from their parent env, as TorchRL's own transforms do: a transform
cannot disagree with the env it sits on. A transform used on its own (on crafted
tensordicts, without an env) takes them as arguments.

Examples:
    >>> from torchrl.envs import TransformedEnv, Compose
    >>> from saint_torchrl import SumoHighwayEnv
    >>> from saint_torchrl.method.rewards import ACCReward, TTCReward
    >>> env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=30), Compose(TTCReward(), ACCReward()))
    >>> td = env.rollout(3)
    >>> td["next", "acc", "reward"].shape
    torch.Size([3, 1])
    >>> env.close()
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import EnvBase, Transform, TransformedEnv

from saint_torchrl.environment import measures
from saint_torchrl.environment.actions import ttc_threshold_of_action
from saint_torchrl.environment.safety import TIME_TO_COLLISION, SafetyMeasure, safety_measure
from saint_torchrl.method.training_configs import (  # written there, torch-free, for the configs; re-exported here
    DEFAULT_EFFICIENCY,
    DEFAULT_TTC_READING,
    EFFICIENCY_READINGS,
    LEGACY_TTC_READING,
    PAPER_ALPHA,
    PAPER_BETA,
    ZHU_COLLISION_PENALTY,
    ZHU_TTC_THRESHOLD,
)
from saint_torchrl.method.ttc_reward_readings import (
    STATEFUL_READINGS,
    Counts,
    WarningState,
    check_reading,
    score,
    ttc_reward,
)

__all__ = [
    "ACCReward",
    "DEFAULT_EFFICIENCY",
    "DEFAULT_TTC_READING",
    "EFFICIENCY_READINGS",
    "LEGACY_TTC_READING",
    "RewardTransform",
    "TTCReward",
    "ZhuReward",
    "comfort_penalty",
    "jerk_bound",
    "lognormal_pdf",
    "log_ttc_penalty",
    "read_threshold",
]

TRAFFIC = "traffic"
THRESHOLD_KEY = ("ttc", "threshold")
# Zhu et al. 2020 (TR-C 117:102662): lognormal fit of human time headways. The fixed TTC*
# (ZHU_TTC_THRESHOLD), the weights (PAPER_ALPHA, PAPER_BETA) and the readings of R_TTC and R_e
# (DEFAULT_TTC_READING, EFFICIENCY_READINGS, ...) are written in method.training_configs, torch-free.
ZHU_MU, ZHU_SIGMA = 0.422618, 0.43659


# the measures R_s has a form for: TTC's (the paper's) and DRAC's analogue (log_drac_penalty)
_SAFETY_TERMS = ("time_to_collision", "drac")
# each R_e reading's (measured, congested) traffic entries
_EFFICIENCY_KEYS = {
    "mainline_speed": ("travel_time", "congested_travel_time"),
    "segment_delay": ("segment_delay", "congested_delay"),
}


def read_threshold(tensordict: TensorDictBase, measure: SafetyMeasure = TIME_TO_COLLISION) -> torch.Tensor:
    """The threshold agent's threshold (TTC* in seconds for TTC), shape [..., 1], from the time-t tensordict.

    Without ``("ttc", "threshold")`` it is ``measure``'s threshold of ``("ttc", "action")``.
    """
    threshold = tensordict.get(THRESHOLD_KEY, None)
    if threshold is None:
        action = tensordict.get(("ttc", "action"), None)
        if action is None:
            raise KeyError(
                "the reward needs TTC*: write ('ttc', 'threshold') (seconds) or ('ttc', 'action') "
                "into the tensordict before env.step()"
            )
        threshold = (
            ttc_threshold_of_action(action)
            if measure is TIME_TO_COLLISION
            else torch.as_tensor(measure.threshold_of_action(action))
        )
    return threshold.to(torch.float32).reshape(*tensordict.batch_size, 1)


def lognormal_pdf(x: torch.Tensor, mu: float = ZHU_MU, sigma: float = ZHU_SIGMA) -> torch.Tensor:
    """Lognormal density; 0 for x <= 0 or x = +inf."""
    positive = (x > 0) & torch.isfinite(x)
    safe = torch.where(positive, x, torch.ones_like(x))
    pdf = torch.exp(-((torch.log(safe) - mu) ** 2) / (2 * sigma**2)) / (safe * sigma * math.sqrt(2 * math.pi))
    return torch.where(positive, pdf, torch.zeros_like(pdf))


def jerk_bound(interval: float, accel_bound: float) -> float:
    """Squared largest jerk over an interval, (2 a / dt)^2: the paper's 27.04 at 1 s and 2.6 m/s^2."""
    if not interval > 0:
        raise ValueError(f"decision_interval must be > 0 s, got {interval}")
    if not accel_bound > 0:
        raise ValueError(f"accel_bound must be > 0 m/s^2, got {accel_bound}")
    return round((2.0 * accel_bound / interval) ** 2, 10)


def log_ttc_penalty(
    ttc: torch.Tensor, threshold: torch.Tensor | float, mask: torch.Tensor, min_ttc: float
) -> torch.Tensor:
    """log(TTC / TTC*) where ``mask`` holds and 0 <= TTC <= TTC*, else 0 (elementwise, <= 0).

    TTC is floored at ``min_ttc`` so a touching vehicle costs log(min_ttc / TTC*), not
    -inf; a TTC* of 0 gives 0 everywhere. Shared by R_s (SAINT) and F_TTC (Zhu).
    """
    star = torch.as_tensor(threshold, dtype=ttc.dtype)
    inside = mask & (ttc >= 0) & (ttc <= star) & (star > 0)
    log_ratio = torch.log(ttc.clamp(min=min_ttc) / star.clamp(min=min_ttc))
    return torch.where(inside, log_ratio, torch.zeros_like(log_ratio))


def log_drac_penalty(
    drac: torch.Tensor, threshold: torch.Tensor | float, mask: torch.Tensor, min_drac: float, max_drac: float
) -> torch.Tensor:
    """log(DRAC* / DRAC) where ``mask`` holds and DRAC >= DRAC*, else 0 (elementwise, <= 0): R_s's DRAC analogue.

    DRAC warns above its threshold, so the penalty is the log ratio of threshold to measure
    past it, as :func:`log_ttc_penalty`'s is of measure to threshold below TTC*. For one closing
    speed dv, DRAC = dv / (2 TTC): the penalty is R_s's against the TTC threshold dv / (2 DRAC*).
    DRAC* is floored at ``min_drac`` (a DRAC* of 0 warns on every closing vehicle, and costs
    most) and DRAC capped at ``max_drac`` (an overlap's +inf costs log(DRAC* / max_drac), not -inf).

    Examples:
        >>> drac = torch.tensor([0.0, 2.0, 6.0, float("inf")])
        >>> log_drac_penalty(drac, 3.0, torch.ones(4, dtype=torch.bool), 0.1, 60.0)
        tensor([ 0.0000,  0.0000, -0.6931, -2.9957])
    """
    star = torch.as_tensor(threshold, dtype=drac.dtype).clamp(min=min_drac)
    inside = mask & (drac >= star)
    log_ratio = torch.log(star / drac.clamp(min=min_drac, max=max_drac))
    return torch.where(inside, log_ratio.clamp(max=0.0), torch.zeros_like(log_ratio))


def comfort_penalty(jerk: torch.Tensor, valid: torch.Tensor, bound: float) -> torch.Tensor:
    """-mean(jerk^2) / bound over the ``valid`` slots, clipped to [-1, 0]: [..., S] -> [..., 1]."""
    squared = torch.where(valid, jerk**2, torch.zeros_like(jerk))
    mean = squared.sum(-1, keepdim=True) / valid.sum(-1, keepdim=True).clamp(min=1)
    return -(mean / bound).clamp(max=1.0)


def _sum_per_decision(values: torch.Tensor) -> torch.Tensor:
    """[..., K, S] -> [..., 1] sum over sub-steps and slots."""
    return values.flatten(-2).sum(-1, keepdim=True)


def _base_env_attribute(env: EnvBase, name: str):
    """``name`` of the env under every transform; a batched env must agree across its workers."""
    while isinstance(env, TransformedEnv):
        env = env.base_env
    value = getattr(env, name)
    if callable(value):  # ParallelEnv dispatches attribute reads to its workers
        value = value()
    if isinstance(value, list):  # batched envs answer per worker
        if len(set(value)) != 1:
            raise ValueError(f"the workers of {type(env).__name__} disagree on {name}: {value}")
        value = value[0]
    return value


class RewardTransform(Transform):
    """The base of a reward computed from one decision's ``traffic``: subclass it and write ``reward``.

    The transform adds ``reward_key`` (shape ``[..., 1]``, float32) to the env's reward
    spec and writes it at every step from ``reward(tensordict, traffic)``, where
    ``tensordict`` is the time-t tensordict (actions, ``("ttc", "threshold")``; see
    :func:`read_threshold`) and ``traffic`` the step's ``("next", "traffic")``. Put it
    before anything that drops ``traffic`` (``TrafficSummary``).

    A subclass names the ``traffic`` entries it reads in ``traffic_keys`` (the base reads
    none); they become the transform's ``in_keys`` (``("traffic", key)``), as TorchRL's own
    transforms declare theirs, and building the env's specs checks that the transforms
    before this one still provide them: a misordered transform fails when the env is
    composed, not at its first step.

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> class SpeedReward(RewardTransform):
        ...     traffic_keys = ("mean_speed",)
        ...     def reward(self, tensordict, traffic):
        ...         return traffic["mean_speed"] / 33.33  # faster is better
        >>> env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5), SpeedReward(("acc", "reward")))
        >>> env.rollout(3)["next", "acc", "reward"].shape
        torch.Size([3, 1])
        >>> env.close()
    """

    traffic_keys: ClassVar[tuple[str, ...]] = ()  # the traffic entries reward() reads

    def __init__(self, reward_key: str | tuple[str, ...] = "reward"):
        super().__init__(in_keys=[(TRAFFIC, key) for key in self.read_keys()], out_keys=[reward_key])
        self.reward_key = reward_key

    def read_keys(self) -> tuple[str, ...]:
        """The ``traffic`` entries this transform reads (its ``traffic_keys`` unless it says otherwise)."""
        return self.traffic_keys

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        keys = self.read_keys()
        if keys:
            traffic = observation_spec.get(TRAFFIC, None) if TRAFFIC in observation_spec.keys() else None
            missing = [key for key in keys if traffic is None or key not in traffic.keys()]
            if missing:
                raise KeyError(
                    f"{type(self).__name__} reads traffic entries {missing} that the env (after the transforms "
                    f"before it) does not provide: put it before TrafficSummary or any transform that drops them"
                )
        return observation_spec

    def reward(self, tensordict: TensorDictBase, traffic: TensorDictBase) -> torch.Tensor:
        """The reward of one decision, ``[..., 1]``."""
        raise NotImplementedError(f"{type(self).__name__} must implement reward(tensordict, traffic)")

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        traffic = next_tensordict.get(TRAFFIC, None)
        if traffic is None:
            raise KeyError(f"{type(self).__name__} reads ('next', 'traffic'): put it before TrafficSummary")
        next_tensordict.set(self.reward_key, self.reward(tensordict, traffic).to(torch.float32))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        reward_spec[self.reward_key] = Unbounded(shape=(*reward_spec.shape, 1), dtype=torch.float32)
        return reward_spec


class _ComfortReward(RewardTransform):
    """A reward with the comfort term: its jerk bound comes from the env (or the arguments)."""

    def __init__(self, reward_key, decision_interval: float | None, accel_bound: float | None):
        super().__init__(reward_key)
        self._given = {"decision_interval": decision_interval, "accel_bound": accel_bound}
        if decision_interval is not None and not decision_interval > 0:  # bad values fail here, not at step
            raise ValueError(f"decision_interval must be > 0 s, got {decision_interval}")
        if accel_bound is not None and not accel_bound > 0:
            raise ValueError(f"accel_bound must be > 0 m/s^2, got {accel_bound}")
        self._jerk_bound: float | None = None

    @property
    def jerk_bound(self) -> float:
        """(2 a / dt)^2 with the parent env's decision interval and acceleration bound."""
        if self._jerk_bound is None:
            known: dict[str, Any] = dict(self._given)
            parent = self.parent
            if parent is not None:
                env_values = {
                    "decision_interval": _base_env_attribute(parent, "decision_interval"),
                    "accel_bound": _base_env_attribute(parent, "accel_bound"),
                }
                for name, value in env_values.items():
                    if known[name] is not None and known[name] != value:
                        raise ValueError(
                            f"{type(self).__name__}({name}={known[name]}) disagrees with its env's "
                            f"{name}={value}: leave it out, the transform reads it from the env"
                        )
                    known[name] = value
            missing = [name for name, value in known.items() if value is None]
            if missing:
                raise ValueError(
                    f"{type(self).__name__} has no env to read {', '.join(missing)} from: put it on "
                    f"a SumoHighwayEnv or pass {', '.join(missing)}"
                )
            self._jerk_bound = jerk_bound(float(known["decision_interval"]), float(known["accel_bound"]))
        return self._jerk_bound

    def set_container(self, container) -> None:
        super().set_container(container)
        self._jerk_bound = None  # a new parent: read its values again


class TTCReward(RewardTransform):
    """The TTC agent's reward: R_TTC = -a1 * FP - a2 * FN - a3 * AC (paper, section 4.1).

    The measure the agent thresholds is ``measure`` (time to collision, the paper's; see
    :mod:`saint_torchrl.environment.safety`): "TTC < TTC*" below reads "on the measure's
    warning side of its threshold".

    What one FP or FN is depends on ``reading`` (exact definitions in
    :mod:`saint_torchrl.method.ttc_reward_readings`; the study is ``docs/ttc_readings.md``):

    * ``"instantaneous"`` (the literal reading): over every valid (vehicle, sub-step) of
      the interval, FP is TTC < TTC* without a near collision, FN is TTC >= TTC* with one.
    * ``"vehicle_decision"``: per vehicle per decision (any TTC < TTC* in the interval
      versus any near collision).
    * ``"segment_decision"``: per decision for the whole segment (0 or 1 each).
    * ``"event"``, ``"predictive"``, ``"predictive_interval"``: per event: a warning (a
      vehicle's TTC dropping below TTC*, in force for a horizon of 0 s, TTC* or one
      decision interval after its last TTC < TTC*) is FP if that vehicle has no near
      collision while it is in force, scored at the decision where it closes; a
      near-collision onset with no warning in force is FN. These keep per-vehicle state
      across decisions (keyed by ``traffic["vehicle"]``), emptied on reset.

    AC counts the interval's new collisions. Undefined TTC (+inf) is never below TTC*.

    Args:
        alpha: (a1, a2, a3); the paper's (1, 2, 10).
        reward_key: where the reward goes.
        reading: one of :data:`~saint_torchrl.method.ttc_reward_readings.READINGS`.
        decision_interval: s, only for ``"predictive"`` used without an env (on an env it
            is read from it; a value that disagrees is an error).
        measure: the safety measure thresholded, a
            :class:`~saint_torchrl.environment.safety.SafetyMeasure` or its name in
            :data:`~saint_torchrl.environment.safety.SAFETY_MEASURES`.

    Examples:
        >>> from saint_torchrl.method.rewards import TTCReward
        >>> TTCReward(alpha=(1, 2, 10)).alpha
        (1.0, 2.0, 10.0)
        >>> TTCReward(reading="predictive_interval").reading
        'predictive_interval'
    """

    def __init__(
        self,
        alpha: tuple[float, float, float] = PAPER_ALPHA,
        reward_key=("ttc", "reward"),
        *,
        reading: str = DEFAULT_TTC_READING,
        decision_interval: float | None = None,
        measure: str | SafetyMeasure = TIME_TO_COLLISION,
    ):
        if len(alpha) != 3 or any(a < 0 for a in alpha):
            raise ValueError(f"alpha must be three non-negative weights, got {alpha}")
        check_reading(reading)
        self.reading = reading  # read_keys() needs it before the base sets in_keys
        self.measure = safety_measure(measure)
        if reading == "predictive":
            self.measure.check_time("reading='predictive'")
        if decision_interval is not None and not decision_interval > 0:
            raise ValueError(f"decision_interval must be > 0 s, got {decision_interval}")
        super().__init__(reward_key)
        self.alpha = tuple(float(a) for a in alpha)
        self._given_interval = decision_interval
        self._state: WarningState | None = None

    def read_keys(self) -> tuple[str, ...]:
        vehicle = ("vehicle",) if self.reading in STATEFUL_READINGS else ()
        return (self.measure.key, "near_collision", "valid", *vehicle, "collisions")

    @property
    def decision_interval(self) -> float | None:
        """s, the parent env's (or the given one); ``None`` without either."""
        parent = self.parent
        if parent is None:
            return self._given_interval
        env_interval: Any = _base_env_attribute(parent, "decision_interval")
        value = float(env_interval)
        if self._given_interval is not None and self._given_interval != value:
            raise ValueError(
                f"TTCReward(decision_interval={self._given_interval}) disagrees with its env's "
                f"decision_interval={value}: leave it out, the transform reads it from the env"
            )
        return value

    def counts(self, tensordict: TensorDictBase, traffic: TensorDictBase) -> Counts:
        """This decision's FP, FN and TP counts under the transform's reading (advances its state)."""
        threshold = read_threshold(tensordict, self.measure)  # the first thing a caller may have forgotten
        interval = self.decision_interval if self.reading == "predictive" else None
        if self.reading == "predictive" and interval is None:
            raise ValueError("TTCReward(reading='predictive') has no env to read decision_interval from: pass it")
        vehicle = traffic.get("vehicle", None)  # the serials: only the per-event readings need them
        if vehicle is None and self.reading in STATEFUL_READINGS:
            raise KeyError(
                f"TTCReward(reading={self.reading!r}) follows vehicles across decisions: traffic needs 'vehicle'"
            )
        counts, self._state = score(
            self.reading,
            traffic[self.measure.key],
            traffic["near_collision"],
            traffic["valid"],
            vehicle,
            threshold,
            state=self._state,
            decision_interval=interval,
            measure=self.measure,
        )
        return counts

    def reward(self, tensordict, traffic):
        return ttc_reward(self.counts(tensordict, traffic), traffic["collisions"], self.alpha)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if self._state is None or mask is None:
            self._state = None  # a full reset: no vehicle seen yet
        else:
            batch = self._state.deadline.shape[:-1]
            self._state = self._state.reset(mask.reshape(*batch, -1).any(-1))
        return tensordict_reset


class ACCReward(_ComfortReward):
    """The ACC agent's reward: R_ACC = b1 * R_e + b2 * R_s + b3 * R_c (paper, section 4.2).

    * R_e = +1 if the segment is not congested, else -1; ``efficiency`` says how that is
      read (:data:`EFFICIENCY_READINGS`): ``"mainline_speed"``, the segment length over the
      mainline's space-mean speed is at most ``segment_length / congested_speed``
      (``traffic/travel_time`` against ``traffic/congested_travel_time``); or
      ``"segment_delay"``, the mean delay to pass the segment of every vehicle on it,
      mainline and ramp, stopped ones included (``traffic/segment_delay``), is at most
      that of passing it at the congested speed (``traffic/congested_delay``).
    * R_s = sum over valid vehicles with 0 <= TTC_i <= TTC* of log(TTC_i / TTC*),
      averaged over the interval's sub-steps; TTC_i is floored at ``min_ttc`` so a
      touching vehicle costs log(min_ttc / TTC*), not -inf; 0 when TTC* = 0. With
      ``measure="drac"`` (method ``saint_drac``) its analogue: over valid vehicles with
      DRAC_i >= DRAC*, log(DRAC* / DRAC_i) (:func:`log_drac_penalty`; DRAC* floored at
      ``min_drac``, DRAC_i capped at ``max_drac``).
    * R_c = -mean(jerk^2) / (2 a / dt)^2 over vehicles with a valid jerk, clipped to
      [-1, 0], with the env's decision interval dt and acceleration bound a;
      (2 * 2.6 / 1)^2 is the paper's 27.04.

    Args:
        beta: (b1, b2, b3); the paper's (1, 1, 1).
        min_ttc: s, floor of TTC_i in the log.
        reward_key: where the reward goes.
        decision_interval: s, only for a transform used without an env (on an env it is
            read from it; a value that disagrees is an error).
        accel_bound: m/s^2, likewise.
        efficiency: the reading of R_e, one of :data:`EFFICIENCY_READINGS`.
        measure: the threshold agent's measure R_s reads: TTC (the paper's) or DRAC.
        min_drac: m/s^2, floor of DRAC* in R_s's DRAC analogue.
        max_drac: m/s^2, cap of DRAC_i there (about 5 g: beyond any braking, so an overlap counts finitely).

    Examples:
        >>> from saint_torchrl.method.rewards import ACCReward
        >>> ACCReward(decision_interval=2.0, accel_bound=2.6).jerk_bound
        6.76
        >>> ACCReward(measure="time_headway")
        Traceback (most recent call last):
        ...
        ValueError: ACCReward's R_s is defined for measure time_to_collision or drac, got 'time_headway'
    """

    def read_keys(self) -> tuple[str, ...]:
        efficiency = _EFFICIENCY_KEYS[self.efficiency_reading]
        return (*efficiency, self.measure.key, "valid", "jerk", "jerk_valid")

    def __init__(
        self,
        beta: tuple[float, float, float] = PAPER_BETA,
        *,
        min_ttc: float = 0.1,
        reward_key=("acc", "reward"),
        decision_interval: float | None = None,
        accel_bound: float | None = None,
        efficiency: str = DEFAULT_EFFICIENCY,
        measure: str | SafetyMeasure = TIME_TO_COLLISION,
        min_drac: float = 0.1,
        max_drac: float = 50.0,
    ):
        if len(beta) != 3:
            raise ValueError(f"beta must be three weights, got {beta}")
        self.measure = safety_measure(measure)  # read_keys() needs it before the base sets in_keys
        if self.measure.key not in _SAFETY_TERMS:
            raise ValueError(
                f"ACCReward's R_s is defined for measure {' or '.join(_SAFETY_TERMS)}, got {self.measure.key!r}"
            )
        if not 0 < min_drac < max_drac:
            raise ValueError(f"min_drac and max_drac must satisfy 0 < min_drac < max_drac, got {min_drac}, {max_drac}")
        self.min_drac, self.max_drac = float(min_drac), float(max_drac)
        if efficiency not in EFFICIENCY_READINGS:
            raise ValueError(f"efficiency must be one of {', '.join(EFFICIENCY_READINGS)}; got {efficiency!r}")
        self.efficiency_reading = efficiency  # read_keys() needs it before the base sets in_keys
        if not min_ttc > 0:
            raise ValueError(f"min_ttc must be > 0 s, got {min_ttc}")
        super().__init__(reward_key, decision_interval, accel_bound)
        self.beta = tuple(float(b) for b in beta)
        self.min_ttc = float(min_ttc)

    def safety(self, threshold: torch.Tensor, traffic: TensorDictBase) -> torch.Tensor:
        """R_s, [..., 1]."""
        star = threshold.unsqueeze(-1)  # [..., 1, 1]
        values, valid = traffic[self.measure.key], traffic["valid"]
        if self.measure.key == "drac":
            penalty = log_drac_penalty(values, star, valid, self.min_drac, self.max_drac)
        else:
            penalty = log_ttc_penalty(values, star, valid, self.min_ttc)
        return penalty.sum(-1).mean(-1, keepdim=True)

    def efficiency(self, traffic: TensorDictBase) -> torch.Tensor:
        """R_e, [..., 1]."""
        measured, congested = _EFFICIENCY_KEYS[self.efficiency_reading]
        fast = traffic[measured] <= traffic[congested]
        return torch.where(fast, 1.0, -1.0)

    def comfort(self, traffic: TensorDictBase) -> torch.Tensor:
        """R_c, [..., 1]."""
        return comfort_penalty(traffic["jerk"], traffic["jerk_valid"], self.jerk_bound)

    def reward(self, tensordict, traffic):
        b1, b2, b3 = self.beta
        safety = self.safety(read_threshold(tensordict, self.measure), traffic)
        return b1 * self.efficiency(traffic) + b2 * safety + b3 * self.comfort(traffic)


class ZhuReward(_ComfortReward):
    """The Zhu et al. (2020) reward, over the equipped vehicles, for the ACC agent.

    Per equipped vehicle and sub-step: F_TTC = log(TTC / 4) if 0 <= TTC <= 4 else 0
    (TTC floored at ``min_ttc``) and F_e = lognormal pdf of the time headway
    (mu = 0.422618, sigma = 0.43659; -1 if the headway is <= 0), both averaged; plus
    F_jerk = -mean(jerk^2) / (2 a / dt)^2 over equipped vehicles: the paper's
    interval-scaled comfort bound (Zhu's own -jerk^2/3600 at 0.1 s corresponds to
    ``|a| <= 3 m/s^2``; ours uses the env's acceleration bound, as SAINT's R_c does, so both
    methods share one comfort scale). Zero when no equipped vehicle is on the road.
    The log-TTC and comfort terms are SAINT's (:func:`log_ttc_penalty`,
    :func:`comfort_penalty`) with Zhu's threshold and vehicles.

    Zhu et al. also charge -100 when the ego vehicle collides, and end its episode there.
    Here one agent drives every equipped vehicle, so the penalty is charged for each new
    collision an equipped vehicle drove into (``traffic/equipped_collisions``), averaged
    over the equipped vehicle-sub-steps as F_TTC and F_e are (each a per-vehicle, per-0.1 s
    reward of Zhu's, averaged over the fleet); the episode does *not* end: one vehicle's
    crash does not stop the others', and ending a 7-minute fleet episode at its first crash
    would leave the agent hardly any decisions after one.

    Args:
        ttc_threshold: s, Zhu's fixed TTC* (4).
        collision_penalty: charged per collision an equipped vehicle causes (Zhu et al.: 100;
            0 switches it off, the reward of runs before it was a setting).
        min_ttc: s.
        reward_key: where the reward goes.
        decision_interval: s, only for a transform used without an env.
        accel_bound: m/s^2, only for a transform used without an env.

    Examples:
        >>> from saint_torchrl.method.rewards import ZhuReward
        >>> ZhuReward().ttc_threshold
        4.0
    """

    def read_keys(self) -> tuple[str, ...]:
        collisions = ("equipped_collisions",) if self.collision_penalty else ()
        return ("equipped", "valid", "time_to_collision", "gap", "speed", "jerk", "jerk_valid", *collisions)

    def __init__(
        self,
        ttc_threshold: float = ZHU_TTC_THRESHOLD,
        *,
        collision_penalty: float = ZHU_COLLISION_PENALTY,
        min_ttc: float = 0.1,
        reward_key=("acc", "reward"),
        decision_interval: float | None = None,
        accel_bound: float | None = None,
    ):
        if not ttc_threshold > 0:
            raise ValueError(f"ttc_threshold must be > 0 s, got {ttc_threshold}")
        if not collision_penalty >= 0:
            raise ValueError(f"collision_penalty must be >= 0, got {collision_penalty}")
        self.collision_penalty = float(collision_penalty)  # read_keys() needs it before the base sets in_keys
        super().__init__(reward_key, decision_interval, accel_bound)
        self.ttc_threshold = float(ttc_threshold)
        self.min_ttc = float(min_ttc)

    def reward(self, tensordict, traffic):
        equipped = traffic["equipped"].unsqueeze(-2) & traffic["valid"]  # [..., K, S]
        f_ttc = log_ttc_penalty(traffic["time_to_collision"], self.ttc_threshold, equipped, self.min_ttc)
        headway = measures.time_headway(traffic["gap"], traffic["speed"])
        f_e = torch.where(headway <= 0, torch.full_like(headway, -1.0), lognormal_pdf(headway))
        f_e = torch.where(equipped, f_e, torch.zeros_like(f_e))
        count = _sum_per_decision(equipped).clamp(min=1)
        f_jerk = comfort_penalty(traffic["jerk"], traffic["jerk_valid"] & traffic["equipped"], self.jerk_bound)
        reward = _sum_per_decision(f_ttc) / count + _sum_per_decision(f_e) / count + f_jerk
        if self.collision_penalty:
            reward = reward - self.collision_penalty * traffic["equipped_collisions"] / count
        return reward
