"""Greedy evaluation of a policy on paired traffic seeds, and the policies of each method.

Run ``i`` of every method uses the same traffic seed, so methods are compared on the
same traffic. Metrics per run (:data:`METRICS`): near collisions as flagged
vehicle-sub-steps (the unit R_TTC counts) and as events (a vehicle entering a
near-collision situation), collisions, mean speed (m/s), mean ``|acceleration|`` (m/s^2),
mean ``|jerk|`` (m/s^3), throughput (vehicles that left the network per hour of episode,
the fill-up of the initially empty road included), the mean decision latency
(ms: wall-clock, the one metric a seed does not reproduce), and the episode return of
every reward the env's transforms write (``ttc_reward``, ``acc_reward``). Beside them,
:data:`SEVERITY_METRICS` split the near-collision events by the follower's speed at the
onset (``at_speed``: at least ``measures.AT_SPEED`` = 5 m/s; ``creep``: slower, queue
creep) and by who and where (equipped or human follower, on the mainline or not).
:data:`SURROGATE_METRICS` are the surrogate safety measures that see risk at speed
(docs/guide/safety.md), counted against the env's ``safety_thresholds``: ``tet`` (s) and
``tit`` (s^2), the time exposed to a TTC at or below 1.5 s and its integral, summed over
vehicles; ``drac_events`` and ``mdrac_events``, a vehicle's DRAC (MDRAC) rising above 3 (3.4)
m/s^2; ``hard_braking_events``, a vehicle's deceleration rising beyond 3 m/s^2;
``pet_conflicts``, merges and diverges with a PET under 2 s, of ``pet_events`` with a PET.
Each is also split into the same groups (``tet_at_speed``, ``tit_human_non_mainline``, ...:
:data:`SURROGATE_GROUP_METRICS`). :data:`COST_METRICS`: ``episode_cost``, the episode sum of
the cost channel's default cost (:class:`~saint_torchrl.method.cost.SafetyCost` with
:class:`~saint_torchrl.method.cost_settings.CostSettings`'s defaults: one per valid
vehicle-sub-step with a TTC under the env's 1.5 s, plus 10 per collision), what a
PPO-Lagrangian agent trained with the default cost is held to (its ``cost_limit``).

Methods (:func:`make_policy`): ``base`` (no intelligent ACC: evaluate it with
``penetration_rate=0``), ``zhu``, ``saint``, ``ablation`` (SAINT-ACC's ACC agent with a
constant TTC* substituted for its TTC agent at evaluation), ``ablation_trained`` (an ACC
agent trained under SAINT-ACC's reward with TTC* held constant, ``method="ablation_trained"``
in training: the ablation that says whether learning TTC* helps), ``fixed`` (SAINT-ACC's
ACC agent with any constant TTC*: the motivation sweep), ``random``, ``ppo``
(SAINT-ACC's two agents trained with PPO, ``recipes/saint_ppo.py``) and ``saint_drac``
(SAINT-ACC with DRAC the threshold agent's measure, ``method="saint_drac"`` in training).
An agent of one's own trained on the multi-agent env (IPPO, MAPPO: ``recipes/marl_ppo.py``)
plays on a :class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv` with as many
slots as it was trained with (:func:`policy_env`): the same traffic seeds, demand and metrics,
read from the same ``traffic``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from saint_torchrl.environment import measures
from saint_torchrl.environment.actions import (
    GAP_ACTIONS,
    MAX_TTC_THRESHOLD,
    TTC_ACTIONS,
    action_of_gap,
    action_of_ttc_threshold,
)
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
from saint_torchrl.environment.safety import SafetyThresholds, safety_measure
from saint_torchrl.method.agents import GreedyDecision
from saint_torchrl.method.cost import CostSettings, SafetyCost, default_threshold
from saint_torchrl.method.policy_file import PolicyFile
from saint_torchrl.method.training_configs import ABLATION_TTC_THRESHOLD, ZHU_TTC_THRESHOLD
from saint_torchrl.reproduction.sweep_plan import (  # torch-free, for SweepPlan; re-exported here
    EVALUATION_METHODS,
    check_agent_name,
)

__all__ = [
    "COST_METRICS",
    "METRICS",
    "EVALUATION_METHODS",
    "SEVERITY_METRICS",
    "SURROGATE_GROUP_METRICS",
    "SURROGATE_METRICS",
    "ConstantActions",
    "RandomActions",
    "base_policy",
    "constant_threshold",
    "evaluate",
    "make_policy",
    "play_episode",
    "policy_env",
    "register_python_policy",
    "run_episode",
]

Policy = Callable[[TensorDictBase], TensorDictBase]
METRICS = (
    "near_collisions",
    "near_collision_events",
    "collisions",
    "mean_speed",
    "mean_abs_accel",
    "mean_abs_jerk",
    "throughput",
    "decision_ms",
)
# near-collision events by severity (measures.event_groups): every row written since they exist has
# them, older rows do not, so they are summarised where present and never make a results file stale
SEVERITY_METRICS = tuple(f"near_collision_events_{group}" for group in measures.EVENT_GROUPS)
# the surrogate safety measures (measures.*, thresholds: the env's SafetyThresholds) per run, and by group;
# like SEVERITY_METRICS, rows written before them lack them and stay readable
SURROGATE_METRICS = (
    "tet",
    "tit",
    "drac_events",
    "mdrac_events",
    "hard_braking_events",
    "pet_conflicts",
    "pet_events",
)
SURROGATE_GROUP_METRICS = tuple(f"{metric}_{group}" for metric in SURROGATE_METRICS for group in measures.EVENT_GROUPS)
# the cost channel's default cost summed over the episode; like SURROGATE_METRICS, older rows lack it
COST_METRICS = ("episode_cost",)
_SUMMED = {"near_collisions", "collisions"}  # per-decision scalars summed over the episode
_AVERAGED = ("mean_speed", "mean_abs_accel", "mean_abs_jerk")  # averaged over decisions
# the training method of the checkpoint each evaluation method loads (the others need none)
TRAINED_AS = {"zhu": "zhu", "ablation_trained": "ablation_trained", "ppo": "saint", "saint_drac": "saint_drac"}
REWARD_AGENTS = ("ttc", "acc")


class RandomActions:
    """Uniform random gap and TTC* per decision, from its own seeded generator.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = RandomActions(seed=0)(TensorDict())
        >>> 0 <= int(td["acc", "action"]) < 25
        True
    """

    def __init__(self, seed: int = 0):
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.batch_size
        tensordict.set(("acc", "action"), torch.randint(GAP_ACTIONS, shape, generator=self.generator))
        tensordict.set(("ttc", "action"), torch.randint(TTC_ACTIONS, shape, generator=self.generator))
        return tensordict


class ConstantActions:
    """The same gap (m) and TTC* (s) at every decision: a fixed-gap ACC, or Base.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = ConstantActions(gap=10.0)(TensorDict())
        >>> int(td["acc", "action"]), int(td["ttc", "action"])
        (9, 8)
    """

    def __init__(self, gap: float, ttc_threshold: float = ZHU_TTC_THRESHOLD):
        self.gap, self.ttc_threshold = float(gap), float(ttc_threshold)
        self.acc_action = action_of_gap(gap)  # raises off the action grids
        self.ttc_action = action_of_ttc_threshold(ttc_threshold, name="ttc_threshold")

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.batch_size
        tensordict.set(("acc", "action"), torch.full(shape, self.acc_action, dtype=torch.int64))
        tensordict.set(("ttc", "action"), torch.full(shape, self.ttc_action, dtype=torch.int64))
        return tensordict


def constant_threshold(method: str, ttc_threshold: float | None = None) -> float | None:
    """The constant TTC* (s) an evaluation method runs under; None where a TTC agent (or nothing) sets it.

    Args:
        method: one of :data:`EVALUATION_METHODS`.
        ttc_threshold: the constant TTC* asked for: kept for ``fixed`` only (``ablation``'s is
            :data:`~saint_torchrl.method.training_configs.ABLATION_TTC_THRESHOLD`, whatever is asked).

    Examples:
        >>> constant_threshold("ablation"), constant_threshold("fixed", 2.0), constant_threshold("saint", 2.0)
        (4.0, 2.0, None)
    """
    if method == "ablation":
        return ABLATION_TTC_THRESHOLD
    return ttc_threshold if method == "fixed" else None


# Base has no intelligent ACC: with no equipped vehicle the gap reaches no one. It still
# writes a TTC* (Zhu's 4 s) so that reward transforms, if any, score Base's traffic on the
# same footing as Zhu's.
base_policy = ConstantActions(gap=1.0, ttc_threshold=ZHU_TTC_THRESHOLD)


# Python policies of one's own, by name (register_python_policy): they exist in the process that gave them,
# so a sweep of them runs there (reproduction.plan)
_PYTHON_POLICIES: dict[str, Policy] = {}


def register_python_policy(name: str, policy: Policy) -> None:
    """Makes ``policy`` what :func:`make_policy` returns for method ``name`` (no checkpoint), in this process.

    A later registration under the same name replaces it.

    Examples:
        >>> register_python_policy("gap10", ConstantActions(gap=10.0))
        >>> make_policy("gap10").gap
        10.0
    """
    check_agent_name(name)
    if not callable(policy):
        raise ValueError(f"the policy of agent {name!r} must be callable (tensordict -> tensordict), got {policy!r}")
    _PYTHON_POLICIES[name] = policy


def make_policy(
    method: str, checkpoint: str | Path | None = None, *, ttc_threshold: float | None = None, seed: int = 0
) -> Policy:
    """The greedy policy of an evaluation method, or of an agent of one's own.

    Args:
        method: one of :data:`EVALUATION_METHODS`, or the name of an agent of one's own
            (:func:`~saint_torchrl.reproduction.sweep_plan.check_agent_name`): its ``checkpoint``,
            evaluated as it was trained (any method, DQN or PPO), or without one the Python
            policy registered under that name (:func:`register_python_policy`).
        checkpoint: the trained run (``policy.pt``, ``checkpoint.pt`` or a run folder):
            Zhu's for ``zhu``, SAINT-ACC's for ``saint``, ``ablation`` and ``fixed``, the
            PPO-trained SAINT-ACC's for ``ppo``, an ``ablation_trained`` run's for
            ``ablation_trained`` (which acts under the TTC* it was trained with).
        ttc_threshold: the constant TTC* in s for ``fixed`` (``ablation``: 4 s, Zhu's).
        seed: the action seed of ``random``.
    """
    if method not in EVALUATION_METHODS:
        if checkpoint is None and method in _PYTHON_POLICIES:
            return _PYTHON_POLICIES[method]
        if checkpoint is None:
            raise ValueError(
                f"method must be one of {EVALUATION_METHODS}, or an agent's name with its checkpoint (or a Python "
                f"policy registered in this process, register_python_policy), got {method!r}"
            )
        check_agent_name(method)
    elif method == "base":
        return base_policy
    elif method == "random":
        return RandomActions(seed)
    elif checkpoint is None:
        raise ValueError(f"method {method!r} needs a checkpoint")
    threshold = constant_threshold(method, ttc_threshold)
    if method == "fixed" and (threshold is None or not 0.0 <= threshold <= MAX_TTC_THRESHOLD):
        raise ValueError(f"ttc_threshold must be in [0, {MAX_TTC_THRESHOLD:g}] s for method 'fixed', got {threshold}")
    run = PolicyFile.read(checkpoint)
    agents = run.build_agents()
    if method not in EVALUATION_METHODS:  # one's own agent acts as it was trained, whatever its method
        return agents.greedy_policy
    cfg = run.run_config()
    expected = TRAINED_AS.get(method, "saint")
    algorithm = "ppo" if method == "ppo" else "dqn"
    if cfg["method"] != expected or cfg["algorithm"] != algorithm:
        raise ValueError(
            f"method {method!r} needs a {algorithm} {expected} checkpoint, {checkpoint} is a "
            f"{cfg['algorithm']} {cfg['method']} run"
        )
    if threshold is None:  # zhu, saint, ppo, ablation_trained, saint_drac: as trained
        return agents.greedy_policy
    return GreedyDecision(agents["acc"].network, constant_threshold=threshold).eval()


def policy_env(policy: Policy, **env_kwargs) -> SumoHighwayEnv:
    """The env a policy plays on: ``SumoHighwayEnv``, or the multi-agent env for a per-vehicle policy.

    A policy with a ``max_agents`` (:class:`~saint_torchrl.method.marl_learners.MultiAgentGreedy`:
    IPPO, MAPPO) decides for that many agent slots, so it plays on a
    :class:`~saint_torchrl.environment.multi_agent.MultiAgentHighwayEnv` of as many; the
    traffic, its seeds and the metrics read from it are the same as every other method's.

    Args:
        policy: the greedy policy.
        **env_kwargs: the env's arguments (seed and traffic condition).

    Examples:
        >>> type(policy_env(base_policy, seed=1)).__name__
        'SumoHighwayEnv'
    """
    slots = getattr(policy, "max_agents", None)
    if slots is None:
        return SumoHighwayEnv(**env_kwargs)
    return MultiAgentHighwayEnv(max_agents=slots, **env_kwargs)


def play_episode(env: EnvBase, policy: Policy) -> Iterator[tuple[TensorDictBase, float]]:
    """One greedy episode, decision by decision: the one episode loop of the package.

    Yields, after every ``env.step``, the step's tensordict (with ``("next", "traffic")``)
    and the wall time the policy took for that decision (ms). Runs without gradients
    and with deterministic exploration. The traffic of a decision is not carried into
    the next one.

    Examples:
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = SumoHighwayEnv("onramp", seed=3, episode_length=5)
        >>> decisions = [td for td, _ in play_episode(env, base_policy)]
        >>> len(decisions), bool(decisions[-1]["next", "done"])
        (5, True)
        >>> env.close()
    """
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        while True:
            start = time.perf_counter()
            td = policy(td)
            latency = (time.perf_counter() - start) * 1e3
            td = env.step(td)
            yield td, latency
            if bool(td.get(("next", "done")).any()):
                return
            td = step_mdp(td.exclude(("next", "traffic")), exclude_action=False)


def run_episode(env: EnvBase, policy: Policy, *, keep_latencies: bool = False) -> dict[str, Any]:
    """One greedy episode; returns the run's metrics (traffic tensors are not kept).

    On the multi-agent env the metrics also hold ``unslotted_total``: the episode's equipped
    vehicles that found every agent slot taken (and drove at the fleet gap instead).

    Args:
        env: a :class:`~saint_torchrl.environment.highway.SumoHighwayEnv`, possibly transformed.
        policy: called once per decision.
        keep_latencies: also return ``latencies_ms``, the wall time of every decision.
    """
    totals = dict.fromkeys(_AVERAGED + tuple(_SUMMED) + ("near_collision_events", "arrivals", *SEVERITY_METRICS), 0.0)
    returns: dict[str, float] = {}
    latencies: list[float] = []
    base = getattr(env, "base_env", env)
    interval = float(base.decision_interval)
    thresholds = getattr(base, "safety_thresholds", SafetyThresholds())
    surrogates = _SurrogateTally(thresholds, interval)
    cost = _default_cost(thresholds, float(base.step_length))
    episode_cost = 0.0
    previous_flags = None
    for td, latency in play_episode(env, policy):
        latencies.append(latency)
        traffic = td.get(("next", "traffic"))
        for key in _AVERAGED:
            totals[key] += float(traffic[key].mean())
        for key in (*_SUMMED, "arrivals"):
            totals[key] += float(traffic[key].sum())
        flags = traffic.get("near_collision", None)
        if flags is None:
            raise KeyError(
                "run_episode counts near-collision events from the per-vehicle traffic, which this env drops: "
                "build it with make_env(..., keep_traffic=True) (or without TrafficSummary)"
            )
        events = measures.onsets(flags, previous_flags)
        totals["near_collision_events"] += float(events.sum())
        groups = measures.event_groups(events, traffic["speed"], traffic["equipped"], traffic["mainline"])
        for group, count in groups.items():
            totals[f"near_collision_events_{group}"] += count
        previous_flags = flags[-1]
        surrogates.add(traffic)
        episode_cost += float(cost.cost(traffic).sum())
        for agent in REWARD_AGENTS:
            reward = td.get(("next", agent, "reward"), None)
            if reward is not None:
                returns[f"{agent}_reward"] = returns.get(f"{agent}_reward", 0.0) + float(reward.sum())
    decisions = len(latencies)
    metrics: dict[str, Any] = {key: totals[key] / decisions for key in _AVERAGED}
    metrics.update({key: totals[key] for key in (*_SUMMED, "near_collision_events")})
    metrics["throughput"] = totals["arrivals"] * 3600.0 / (decisions * interval)
    metrics["decision_ms"] = sum(latencies) / decisions
    metrics = {key: metrics[key] for key in METRICS}
    metrics.update({key: totals[key] for key in SEVERITY_METRICS})
    metrics.update(surrogates.totals)
    metrics["episode_cost"] = episode_cost
    unslotted = td.get(("next", "unslotted_total"), None)  # the multi-agent env: vehicles that found no slot
    if unslotted is not None:
        metrics["unslotted_total"] = int(unslotted.sum())
    if keep_latencies:
        metrics["latencies_ms"] = latencies
    return {**metrics, **returns}


def _default_cost(thresholds: SafetyThresholds, step_length: float) -> SafetyCost:
    """The cost channel's default cost, counted against the env's thresholds (as a training env's is)."""
    settings = CostSettings()
    measure = safety_measure(settings.measure, name="cost.measure")
    return SafetyCost(
        measure,
        kind=settings.kind,
        threshold=default_threshold(measure, thresholds) if settings.threshold is None else settings.threshold,
        collision_weight=settings.collision_weight,
        step_length=step_length,
    )


class _SurrogateTally:
    """The surrogate safety metrics of one episode, decision by decision (run_episode's part)."""

    def __init__(self, thresholds, interval: float):
        self.thresholds, self.interval = thresholds, interval
        self.totals = dict.fromkeys((*SURROGATE_METRICS, *SURROGATE_GROUP_METRICS), 0.0)
        self.previous: dict[str, torch.Tensor] = {}  # the last sub-step's flags, for onsets across decisions

    def _add(self, metric: str, values: torch.Tensor, traffic) -> None:
        self.totals[metric] += float(values.sum())
        groups = measures.grouped_sums(values, traffic["speed"], traffic["equipped"], traffic["mainline"])
        for group, value in groups.items():
            self.totals[f"{metric}_{group}"] += value

    def add(self, traffic) -> None:
        t = self.thresholds
        valid = traffic["valid"]
        dt = self.interval / valid.shape[0]
        # per sub-step, not the env's per-vehicle tet/tit: the split by speed needs each sub-step's speed
        exposed, shortfall = measures.ttc_exposure(traffic["time_to_collision"], t.ttc_exposure)
        exposed = exposed & valid
        self._add("tet", exposed.to(torch.float64) * dt, traffic)
        self._add("tit", torch.where(exposed, shortfall.to(torch.float64), 0.0) * dt, traffic)
        flags = {
            "drac_events": valid & (traffic["drac"] > t.drac),
            "mdrac_events": valid & (traffic["mdrac"] > t.mdrac),
            "hard_braking_events": valid & measures.hard_braking(traffic["accel"], t.hard_braking),
        }
        for metric, flag in flags.items():
            self._add(metric, measures.onsets(flag, self.previous.get(metric)), traffic)
            self.previous[metric] = flag[-1]
        pet = traffic["post_encroachment_time"]
        self._add("pet_events", torch.isfinite(pet), traffic)
        self._add("pet_conflicts", pet < t.pet, traffic)


def evaluate(make_env: Callable[[int], EnvBase], policy: Policy, seeds: Sequence[int]) -> list[dict[str, float]]:
    """Runs one greedy episode per seed, each in a fresh env from ``make_env(seed)``."""
    results = []
    for seed in seeds:
        env = make_env(seed)
        try:
            results.append({"seed": seed, **run_episode(env, policy)})
        finally:
            env.close()
    return results
