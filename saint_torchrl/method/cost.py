"""The cost channel of a constrained MDP: ``("next", "cost")`` each decision from a safety measure.

Safe RL keeps safety apart from the reward: a per-step *cost* and a limit on its episode sum
(Safety-Gymnasium, OmniSafe). :class:`SafetyCost` writes one from any registered
:class:`~saint_torchrl.environment.safety.SafetyMeasure` (TTC, DRAC, MDRAC, time headway,
PET, hard braking): per valid vehicle and sub-step on the measure's warning side of a
threshold, 1 (``kind="indicator"``) or how far past it times the sub-step length
(``kind="graded"``: for TTC the time integrated TTC, TIT, in s^2; for DRAC the DRAC excess
in m/s), plus ``collision_weight`` per real collision of the interval.

The key, shape and spec follow TorchRL's ``SafetyGymnasiumWrapper``
(``torchrl/envs/libs/safety_gymnasium.py``): a top-level ``"cost"`` in the *observation*
spec, ``Unbounded`` of the env's batch shape (no trailing 1, unlike a reward) and float64,
0 at reset; code written for TorchRL's Safety-Gymnasium envs reads it as it reads theirs.
:class:`EpisodeCost` sums it over the episode into ``"episode_cost"`` (TorchRL's
``RewardSum``, which looks for its keys in the reward spec only, reading the observation spec).

Examples:
    >>> from torchrl.envs import Compose, TransformedEnv
    >>> from saint_torchrl import SumoHighwayEnv
    >>> env = TransformedEnv(SumoHighwayEnv("onramp", seed=0, episode_length=5), Compose(SafetyCost(), EpisodeCost()))
    >>> td = env.rollout(3)
    >>> td["next", "cost"].shape, td["next", "cost"].dtype, bool((td["next", "cost"] >= 0).all())
    (torch.Size([3]), torch.float64, True)
    >>> env.close()
"""

from __future__ import annotations

from typing import Any, cast

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import RewardSum

from saint_torchrl.environment.safety import SafetyMeasure, SafetyThresholds, safety_measure
from saint_torchrl.method.cost_settings import COST_KINDS, DEFAULT_COLLISION_COST, CostSettings  # re-exported
from saint_torchrl.method.rewards import RewardTransform, _base_env_attribute

__all__ = [
    "COST_KEY",
    "COST_KINDS",
    "EPISODE_COST_KEY",
    "CostSettings",
    "EpisodeCost",
    "SafetyCost",
    "default_threshold",
    "mean_episode_cost",
]

COST_KEY = "cost"  # TorchRL's SafetyGymnasiumWrapper's key
EPISODE_COST_KEY = "episode_cost"
COST_DTYPE = torch.float64  # what SafetyGymnasiumWrapper declares


def default_threshold(measure: SafetyMeasure, thresholds: SafetyThresholds) -> float:
    """The threshold of ``measure`` in ``thresholds`` (the env's): what its exceedances are counted against.

    TTC's is TET's exposure threshold, so the graded TTC cost is the env's TIT; hard braking's
    is the negative of the braking magnitude (the measure is the acceleration).

    Raises:
        ValueError: a measure ``SafetyThresholds`` has no threshold for (time headway).

    Examples:
        >>> from saint_torchrl.environment.safety import HARD_BRAKING, TIME_TO_COLLISION
        >>> thresholds = SafetyThresholds()
        >>> default_threshold(TIME_TO_COLLISION, thresholds), default_threshold(HARD_BRAKING, thresholds)
        (1.5, -3.0)
    """
    by_key = {
        "time_to_collision": thresholds.ttc_exposure,
        "drac": thresholds.drac,
        "mdrac": thresholds.mdrac,
        "post_encroachment_time": thresholds.pet,
        "accel": -thresholds.hard_braking,
    }
    if measure.key not in by_key:
        raise ValueError(
            f"cost.threshold is needed for cost.measure={measure.key!r}: SafetyThresholds has no {measure.symbol} "
            f"threshold (it has one for {', '.join(by_key)})"
        )
    return float(by_key[measure.key])


def mean_episode_cost(data: TensorDictBase) -> float | None:
    """The mean ``episode_cost`` of the episodes that end in ``data`` (collected steps); None where none ends."""
    done = data.get(("next", "done")).squeeze(-1)
    if not done.any():
        return None
    return data.get(("next", EPISODE_COST_KEY))[done].mean().item()


class SafetyCost(RewardTransform):
    """Writes the cost of each decision, ``("next", "cost")``, from a safety measure of ``traffic``.

    Per valid vehicle-sub-step ``x`` of the measure (``traffic[measure.key]``, ``[..., K, S]``)
    on its warning side of the threshold (below for TTC, above for DRAC): 1 (``"indicator"``),
    or ``|threshold - x| * dt`` (``"graded"``, dt the env's step length; the excess capped at
    the width of the measure's threshold grid, so that an infinite MDRAC stays finite); summed over the
    decision, plus ``collision_weight`` times the interval's collisions. Never negative; 0 at
    reset. The threshold defaults to the env's :class:`~saint_torchrl.environment.safety.SafetyThresholds`
    value for the measure (:func:`default_threshold`), read from the parent env as the reward
    transforms read theirs; the graded cost's dt likewise.

    Put it before :class:`~saint_torchrl.environment.traffic.TrafficSummary` (it reads the
    per-vehicle tensors): building the env's specs checks that.

    Args:
        measure: a :class:`~saint_torchrl.environment.safety.SafetyMeasure` or its key in
            :data:`~saint_torchrl.environment.safety.SAFETY_MEASURES`.
        kind: ``"indicator"`` or ``"graded"`` (:data:`COST_KINDS`).
        threshold: in the measure's unit; ``None``: the env's (:func:`default_threshold`).
        collision_weight: the cost of one real collision, >= 0.
        cost_key: where the cost goes (``"cost"``, TorchRL's Safety-Gymnasium key).
        step_length: s, the graded cost's dt, only for a transform used without an env.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> cost = SafetyCost("drac", kind="graded", threshold=3.0, collision_weight=10.0, step_length=0.1)
        >>> traffic = TensorDict(
        ...     drac=torch.tensor([[[0.0, 5.0], [4.0, 9.0]]]), valid=torch.tensor([[[True, True], [True, False]]]),
        ...     collisions=torch.tensor([[1]]), batch_size=[1],
        ... )
        >>> cost.cost(traffic)  # (5 - 3) * 0.1 + (4 - 3) * 0.1 + 10 * 1 collision; 9 is no valid vehicle's
        tensor([10.3000], dtype=torch.float64)
        >>> SafetyCost("jerk")
        Traceback (most recent call last):
        ...
        ValueError: cost.measure must be one of time_to_collision, drac, mdrac, time_headway, \
post_encroachment_time, accel or a SafetyMeasure; got 'jerk'
    """

    def __init__(
        self,
        measure: str | SafetyMeasure = CostSettings.measure,
        *,
        kind: str = CostSettings.kind,
        threshold: float | None = None,
        collision_weight: float = DEFAULT_COLLISION_COST,
        cost_key: str = COST_KEY,
        step_length: float | None = None,
    ):
        CostSettings(kind=kind, threshold=threshold, collision_weight=collision_weight).validate()
        self.measure = safety_measure(measure, name="cost.measure")  # read_keys() needs it before the base
        if step_length is not None and not step_length > 0:
            raise ValueError(f"step_length must be > 0 s, got {step_length}")
        super().__init__(cost_key)
        self.kind = kind
        self.collision_weight = float(collision_weight)
        self._given = {"threshold": threshold, "step_length": step_length}
        self._resolved: dict[str, float] | None = None

    @classmethod
    def from_settings(cls, settings: CostSettings) -> SafetyCost:
        """The transform a run's :class:`CostSettings` describe."""
        settings.validate()
        return cls(
            settings.measure,
            kind=settings.kind,
            threshold=settings.threshold,
            collision_weight=settings.collision_weight,
        )

    def read_keys(self) -> tuple[str, ...]:
        return (self.measure.key, "valid", "collisions")

    def _settings(self) -> dict[str, float]:
        """The threshold and dt, from the arguments or else from the parent env (its ``SafetyThresholds``)."""
        if self._resolved is None:
            parent = self.parent
            threshold, step_length = self._given["threshold"], self._given["step_length"]
            if threshold is None:
                thresholds: Any = (
                    SafetyThresholds() if parent is None else _base_env_attribute(parent, "safety_thresholds")
                )
                threshold = default_threshold(self.measure, thresholds)
            if parent is not None:
                env_step = float(cast(float, _base_env_attribute(parent, "step_length")))
                if step_length is not None and step_length != env_step:
                    raise ValueError(
                        f"SafetyCost(step_length={step_length}) disagrees with its env's step_length={env_step}: "
                        f"leave it out, the transform reads it from the env"
                    )
                step_length = env_step
            if step_length is None and self.kind == "graded":
                raise ValueError("SafetyCost(kind='graded') has no env to read step_length from: pass it")
            self._resolved = {"threshold": float(threshold), "step_length": float(step_length or 0.0)}
        return self._resolved

    @property
    def threshold(self) -> float:
        """The threshold in the measure's unit (the given one, or the env's)."""
        return self._settings()["threshold"]

    def set_container(self, container) -> None:
        super().set_container(container)
        self._resolved = None  # a new parent: read its values again

    def cost(self, traffic: TensorDictBase) -> torch.Tensor:
        """One decision's cost, float64 of ``traffic``'s batch shape."""
        settings = self._settings()
        threshold = settings["threshold"]
        values = traffic[self.measure.key].to(COST_DTYPE)
        past = self.measure.warns(values, threshold) & traffic["valid"]
        if self.kind == "indicator":
            per_step = past.to(COST_DTYPE)
        else:
            # an undefined value (TTC's +inf, DRAC's 0) never warns; an infinite one that does (MDRAC
            # under the reaction time) costs the widest excess the measure's threshold grid spans
            span = self.measure.grid_step * (self.measure.grid_size - 1)
            excess = (values - threshold).abs().clamp(max=span) * settings["step_length"]
            per_step = torch.where(past, excess, torch.zeros_like(excess))
        collisions = traffic["collisions"].to(COST_DTYPE).reshape(traffic.batch_size)
        return per_step.flatten(-2).sum(-1) + self.collision_weight * collisions

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec = super().transform_observation_spec(observation_spec)  # the traffic it reads is there
        self._settings()  # a measure without a threshold fails now, before any SUMO starts
        observation_spec[self.reward_key] = Unbounded(shape=observation_spec.shape, dtype=COST_DTYPE)
        return observation_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        return reward_spec  # a cost is no reward: TorchRL's wrapper declares it beside the observations

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        traffic = next_tensordict.get("traffic", None)
        if traffic is None:
            raise KeyError("SafetyCost reads ('next', 'traffic'): put it before TrafficSummary")
        next_tensordict.set(self.reward_key, self.cost(traffic))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        tensordict_reset.set(self.reward_key, torch.zeros(tensordict_reset.batch_size, dtype=COST_DTYPE))
        return tensordict_reset


class EpisodeCost(RewardSum):
    """TorchRL's ``RewardSum`` over the cost: ``"episode_cost"``, the cost summed since the episode began.

    ``RewardSum(in_keys=["cost"], out_keys=["episode_cost"])`` refuses a key outside the reward
    spec, where TorchRL's Safety-Gymnasium convention puts the cost; this one reads its spec
    from the observation spec and is otherwise ``RewardSum`` (its sum, its reset keys).

    Args:
        in_keys: the costs summed.
        out_keys: their episode sums, one per cost.

    Examples:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> base = SumoHighwayEnv("onramp", seed=0, episode_length=5)
        >>> env = TransformedEnv(base, Compose(SafetyCost(), EpisodeCost()))
        >>> td = env.rollout(3)
        >>> bool((td["next", "episode_cost"] == td["next", "cost"].cumsum(0)).all())
        True
        >>> env.close()
    """

    def __init__(self, in_keys=(COST_KEY,), out_keys=(EPISODE_COST_KEY,)):
        super().__init__(in_keys=list(in_keys), out_keys=list(out_keys))

    def _generate_episode_reward_spec(self) -> Composite:
        parent = self.parent
        if parent is None:
            raise ValueError("EpisodeCost reads its spec from its env: put it on one")
        observation_spec = parent.full_observation_spec
        spec = Composite()
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            if in_key not in observation_spec.keys(True):
                raise KeyError(f"EpisodeCost sums {in_key!r}, which the env does not write: put it after SafetyCost")
            spec[out_key] = observation_spec[in_key].clone()
        return spec

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        for out_key in self.out_keys:
            zero = torch.zeros(tensordict_reset.batch_size, dtype=COST_DTYPE)
            previous = None if tensordict is None else tensordict.get(out_key, None)
            if previous is not None and mask is not None:  # a partial reset keeps the other envs' sums
                zero = torch.where(mask.reshape(previous.shape), zero, previous)
            tensordict_reset.set(out_key, zero)
        return tensordict_reset
