"""The settings of a training run: its config dataclasses and the constants their defaults are, torch-free.

:class:`RunConfig` (the fields every run has, the cost channel's :class:`CostSettings` among
them), :class:`TrainConfig` (DQN, with the paper's Table 1 nested as :class:`AgentSettings`),
:class:`PPOConfig` (with :class:`PPOSettings`) and :class:`PPOLagrangianConfig` (PPO's, with a
cost limit) are the recipes' command lines; the reward weights, the readings of R_TTC and R_e and the
hierarchy's defaults are written here once. Nothing here imports torch, so a recipe's
``--help`` (and a config's ``validate``) costs no torch import. The modules that use them
re-export them: ``method.rewards`` the reward constants, ``method.ttc_reward_readings``
:data:`READINGS` and :func:`check_reading`, ``method.training`` :class:`AgentSettings`,
``method.runs`` :class:`RunConfig`, ``method.trainer`` :class:`TrainConfig` and
``method.ppo`` :class:`PPOConfig` and :class:`PPOSettings`, ``method.lagrangian``
:class:`PPOLagrangianConfig`.

Examples:
    >>> TrainConfig(method="zhu", seed=3).run_dir(), PPOConfig(seed=3).run_dir()
    (PosixPath('runs/zhu-onramp-s3'), PosixPath('runs/ppo-saint-onramp-s3'))
    >>> TrainConfig(logger="stdout").validate()
    Traceback (most recent call last):
    ...
    ValueError: logger must be one of ('csv', 'wandb', 'both', 'none'), got 'stdout'
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import ClassVar

from saint_torchrl.environment.conditions import DECISION_INTERVAL, EPISODE_LENGTH, STEP_LENGTH, TRAFFIC_SETTINGS
from saint_torchrl.environment.demand import TrafficDemand
from saint_torchrl.environment.vehicles import (
    DEFAULT_ACC,
    DEFAULT_DRIVER,
    LEGACY_ACC,
    LEGACY_DRIVER,
    AccVehicle,
    HumanDriver,
)
from saint_torchrl.method.cost_settings import (
    DEFAULT_COST_LIMIT,
    LAGRANGIAN_INIT,
    LAGRANGIAN_LR,
    CostSettings,
    finite_number,
)

__all__ = [
    "COLLECTOR_BACKENDS",
    "DEFAULT_EFFICIENCY",
    "DEFAULT_TTC_READING",
    "EFFICIENCY_READINGS",
    "LEGACY_TTC_READING",
    "LOGGERS",
    "METHODS",
    "PAPER_ALPHA",
    "PAPER_BETA",
    "READINGS",
    "SETTINGS_BEFORE_THEY_EXISTED",
    "THRESHOLD_MEASURES",
    "TTC_PERIOD",
    "ABLATION_TTC_THRESHOLD",
    "ZHU_COLLISION_PENALTY",
    "ZHU_TTC_THRESHOLD",
    "AgentSettings",
    "CostSettings",
    "PPOConfig",
    "PPOLagrangianConfig",
    "PPOSettings",
    "RunConfig",
    "TrainConfig",
    "check_reading",
    "held_threshold",
]

# "saint": the TTC and ACC agents; "zhu": Zhu et al.'s ACC agent (ZhuReward, TTC* fixed);
# "ablation_trained": SAINT-ACC's ACC agent alone, trained under ACCReward with TTC* held at
# ABLATION_TTC_THRESHOLD (the paper's "ACC agent without the TTC agent", trained as such);
# "saint_drac": SAINT-ACC with DRAC for TTC, its threshold agent's measure (docs/guide/constrained.md)
METHODS = ("saint", "zhu", "ablation_trained", "saint_drac")
# the safety measure a method's threshold agent thresholds (environment.safety.SAFETY_MEASURES' key)
THRESHOLD_MEASURES = {"saint": "time_to_collision", "saint_drac": "drac"}
# the TTC agent decides at every ACC decision (the paper); K > 1 holds its TTC* for K decisions
TTC_PERIOD = 1
# Zhu et al. 2020 (TR-C 117:102662): the fixed TTC*
ZHU_TTC_THRESHOLD = 4.0  # s
# the TTC* the ablations hold (trained: ablation_trained; substituted: the harness's "ablation"): Zhu's
ABLATION_TTC_THRESHOLD = ZHU_TTC_THRESHOLD  # s
# the TTC agent's range of TTC* (environment.actions.MAX_TTC_THRESHOLD, which loads torch)
MAX_HELD_THRESHOLD = 10.0  # s
# Zhu et al.'s collision penalty: -100 when the ego vehicle collides (their episode then ends).
# ZhuReward charges it per collision an equipped vehicle causes, averaged over the fleet like
# its other terms; 0 is the reward of every run before it was a setting.
ZHU_COLLISION_PENALTY = 100.0
PAPER_ALPHA = (1.0, 2.0, 10.0)  # R_TTC weights of FP, FN, collisions (section 4.1)
PAPER_BETA = (1.0, 1.0, 1.0)  # R_ACC weights of efficiency, safety, comfort (section 4.2)
# What one FP / FN of R_TTC can be (method.ttc_reward_readings has them as functions).
READINGS = ("instantaneous", "vehicle_decision", "segment_decision", "event", "predictive", "predictive_interval")
# What one FP / FN of R_TTC is (method.ttc_reward_readings). "event" (a warning or a
# near-collision onset is one record, same instant) is the reading whose best TTC* is
# interior and moves with the traffic under both driver calibrations in the no-learning
# study (docs/ttc_readings.md); "predictive" is degenerate (TTC* = 10 s) in heavy merging
# under the paper-regime drivers. The literal per-sub-step "instantaneous" reading (the
# default before) stays available.
DEFAULT_TTC_READING = "event"
LEGACY_TTC_READING = "instantaneous"  # what runs recorded before the reading was a setting used
# What R_e compares (ACCReward(efficiency=...)): "mainline_speed", the segment length over the
# mainline's space-mean speed against segment_length / congested_speed (the reading of every
# run before R_e was a setting); "segment_delay", the paper's words ("the average delay to pass
# a given highway segment"): the mean delay of every vehicle on the segment, merging and
# exiting ones included, against the delay of passing it at the congested speed.
# "segment_delay" is the default: the paper's words, and the reading that still varies with the
# gap at 80 % penetration where the mainline one is +1 whatever the gap (docs/efficiency_readings.md).
EFFICIENCY_READINGS = ("mainline_speed", "segment_delay")
DEFAULT_EFFICIENCY = "segment_delay"

LOGGERS = ("csv", "wandb", "both", "none")
COLLECTOR_BACKENDS = ("process", "ray")  # where a multi-worker run's collector workers live
# Settings added after runs were already recorded, with the value those runs used: a
# checkpoint that lacks one resumes (and is checked) with that value, not today's default.
# Before the roundabout no run had an entry flow; the ramps' runs record 0.0 for it (RunSpec).
SETTINGS_BEFORE_THEY_EXISTED = {
    "ttc_reading": LEGACY_TTC_READING,
    "driver": LEGACY_DRIVER,
    "entry_inflow": 0.0,
    "acc_vehicle": LEGACY_ACC,
    "step_length": STEP_LENGTH,
    "efficiency": "mainline_speed",
    "zhu_collision_penalty": 0.0,
    "trained_ablation": False,  # SweepPlan: sweeps before the trained ablation evaluated none
    "fused_adam": False,  # every run before it was a setting used Adam's unfused implementation
    "async_collection": False,  # every run before it was a setting collected synchronously
}


def held_threshold(
    method: str, *, zhu_threshold: float = ZHU_TTC_THRESHOLD, ablation_threshold: float = ABLATION_TTC_THRESHOLD
) -> float | None:
    """The constant TTC* (s) a method's ACC agent trains under; None for SAINT-ACC, whose TTC agent sets it.

    Examples:
        >>> held_threshold("zhu"), held_threshold("ablation_trained", ablation_threshold=2.0), held_threshold("saint")
        (4.0, 2.0, None)
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return {"zhu": zhu_threshold, "ablation_trained": ablation_threshold}.get(method)


def check_reading(reading: str, *, name: str = "reading") -> str:
    """``reading`` if it is one of :data:`READINGS`, else ``ValueError`` naming ``name`` and listing them."""
    if reading not in READINGS:
        raise ValueError(f"{name} must be one of {', '.join(READINGS)}; got {reading!r}")
    return reading


@dataclasses.dataclass(frozen=True)
class AgentSettings:
    """The paper's Table 1 (and section 4): the DQN agents' networks, replay and exploration, written once.

    ``TrainConfig.agent`` holds one (the recipes' ``--agent.*`` flags), and
    :func:`~saint_torchrl.method.training.make_agents` and
    :func:`~saint_torchrl.method.training.make_replay_buffer` take it whole. The hierarchy's own
    settings (``ttc_period``, ``zhu_threshold``) belong to the run, not to an agent.

    Examples:
        >>> AgentSettings().lr, AgentSettings(hidden=64).hidden
        (0.0001, 64)
    """

    hidden: int = 30  # units of the Q-networks' hidden layer
    gamma: float = 0.95  # discount per ACC decision
    lr: float = 1e-4  # Adam learning rate
    batch_size: int = 64  # transitions per gradient step
    buffer_size: int = 100_000  # replay capacity per agent, transitions
    target_update_episodes: int = 5  # episodes between hard target-network copies
    eps_init: float = 1.0  # e-greedy start
    eps_end: float = 0.01  # e-greedy floor
    ttc_eps_decay: float = 0.99985  # TTC agent's e-greedy decay per decision
    acc_eps_decay: float = 0.9998  # ACC agent's decay ("slightly smaller")

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field (as its ``--agent.`` flag) and its allowed values."""
        for name in ("batch_size", "buffer_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.{name} must be >= 1, got {getattr(self, name)}")


@dataclasses.dataclass
class RunConfig:
    """The fields every training run has, whatever the algorithm (see ``TrainConfig``, ``PPOConfig``)."""

    # what to train
    method: str = "saint"  # "saint" (TTC + ACC agents), "zhu" (ACC agent, TTC* = 4 s), "ablation_trained", "saint_drac"
    scenario: str = "onramp"  # a catalogue scenario: "onramp", "offramp" or "roundabout"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles, 0..1
    merge_inflow: float = TrafficDemand.merge_inflow  # veh/h entering from the on-ramp
    exit_inflow: float = TrafficDemand.exit_inflow  # veh/h leaving by the off-ramp
    mainline_inflow: float = TrafficDemand.mainline_inflow  # veh/h per mainline lane (paper)
    entry_inflow: float = TrafficDemand.entry_inflow  # veh/h entering at each arm of the roundabout
    driver: str = DEFAULT_DRIVER  # the human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    acc_vehicle: str = DEFAULT_ACC  # the equipped vehicle: a preset of ACC_PRESETS (docs/acc_collisions.md)
    decision_interval: float = DECISION_INTERVAL  # s between ACC decisions (paper)
    episode_length: float = EPISODE_LENGTH  # s of simulated time per episode (paper: 7 min)
    step_length: float = STEP_LENGTH  # s, SUMO's step (ours; the paper gives none: docs/step_length.md)
    seed: int = 0  # seeds torch and the env's episodes
    # budget and collection
    total_frames: int = 42_000  # ACC decisions in all (100 episodes of 420)
    frames_per_batch: int = 10  # decisions per collector iteration, all workers together
    workers: int = 1  # > 1: one SUMO per worker process
    backend: str = "process"  # where workers run: "process" (this machine) or "ray" (pip install -e ".[ray]")
    ray_address: str = ""  # the Ray cluster ("auto", "ray://head:10001"); empty: a local one
    sumo_backend: str = ""  # how the envs drive SUMO: "native", "libsumo" or "traci"; empty: the default (same answers)
    # rewards and hierarchy
    alpha: tuple[float, float, float] = PAPER_ALPHA  # R_TTC weights: false positives, false negatives, collisions
    beta: tuple[float, float, float] = PAPER_BETA  # R_ACC weights: efficiency, safety, comfort
    ttc_period: int = TTC_PERIOD  # the TTC agent decides every K ACC decisions
    zhu_threshold: float = ZHU_TTC_THRESHOLD  # s, Zhu's fixed TTC*
    ablation_threshold: float = ABLATION_TTC_THRESHOLD  # s, the TTC* ablation_trained's ACC agent trains under
    ttc_reading: str = DEFAULT_TTC_READING  # what one FP / FN of R_TTC is (docs/ttc_readings.md)
    efficiency: str = DEFAULT_EFFICIENCY  # R_e: "mainline_speed" or "segment_delay" (docs/efficiency_readings.md)
    zhu_collision_penalty: float = ZHU_COLLISION_PENALTY  # Zhu's charge per collision an equipped car causes (0: none)
    cost: CostSettings = CostSettings()  # the cost channel, logged as episode_cost (docs/guide/constrained.md)
    # output
    logger: str = "csv"  # "csv", "wandb" (offline without an API key), "both" or "none"
    out_dir: str = ""  # run directory; default runs/<method>-<scenario>-s<seed> (PPO: runs/ppo-...)
    checkpoint_frames: int = 4200  # decisions between checkpoints and at the end; whole episodes resume bit-identically
    resume: bool = False  # go on from out_dir's checkpoint.pt
    progress: bool = True  # show a progress bar (drawn by the recipe, through train's progress)
    torch_threads: int = 1  # tiny MLPs: more threads only contend with SUMO for cores
    fused_adam: bool = False  # Adam's fused kernel: faster updates, not the default's bits (docs/guide/speed.md)

    # off-policy runs (TrainConfig) may collect asynchronously; an on-policy run never does
    async_collection: ClassVar[bool] = False
    algorithm: ClassVar[str] = "dqn"  # what trains the run: its saved config's "algorithm" (load_agents rebuilds it)
    run_prefix: ClassVar[str] = ""  # the run folder's prefix (runs/<prefix>-<method>-...): none for DQN runs

    @property
    def remote_workers(self) -> bool:
        """Whether the envs (and the policy's copies) live in other processes than the learner."""
        return self.workers > 1 or self.backend == "ray" or self.async_collection

    def run_dir(self) -> Path:
        prefix = f"{self.run_prefix}-" if self.run_prefix else ""
        return Path(self.out_dir or f"runs/{prefix}{self.method}-{self.scenario}-s{self.seed}")

    def env_kwargs(self) -> dict:
        """The env settings of this run (for :func:`~saint_torchrl.method.training.make_env`): its traffic condition."""
        return {name: getattr(self, name) for name in TRAFFIC_SETTINGS}

    def hierarchy(self) -> dict:
        """How the agents are put together (the keywords of ``make_agents`` and ``make_ppo_agents``)."""
        return {
            "ttc_period": self.ttc_period,
            "zhu_threshold": self.zhu_threshold,
            "ablation_threshold": self.ablation_threshold,
        }

    def simulation_kwargs(self) -> dict:
        """How the envs drive SUMO (``backend``), where the run names one: it changes no number."""
        return {"backend": self.sumo_backend} if self.sumo_backend else {}

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values.

        The budget is whole batches: ``total_frames`` a multiple of ``frames_per_batch`` (the
        message names the nearest valid budgets), each batch split evenly over the workers and
        into whole TTC periods.
        """
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        check_reading(self.ttc_reading, name="ttc_reading")
        AccVehicle.preset(self.acc_vehicle)  # an unknown preset fails here, listing the presets
        if self.efficiency not in EFFICIENCY_READINGS:
            raise ValueError(f"efficiency must be one of {', '.join(EFFICIENCY_READINGS)}; got {self.efficiency!r}")
        for name in ("zhu_threshold", "ablation_threshold"):
            if not 0.0 < getattr(self, name) <= MAX_HELD_THRESHOLD:
                raise ValueError(f"{name} must be in (0, {MAX_HELD_THRESHOLD:g}] s, got {getattr(self, name)}")
        if not self.zhu_collision_penalty >= 0:
            raise ValueError(f"zhu_collision_penalty must be >= 0, got {self.zhu_collision_penalty}")
        self.cost.validate()
        HumanDriver.preset(self.driver)  # an unknown preset fails here, listing the presets
        if self.logger not in LOGGERS:
            raise ValueError(f"logger must be one of {LOGGERS}, got {self.logger!r}")
        if self.backend not in COLLECTOR_BACKENDS:
            raise ValueError(f"backend must be one of {COLLECTOR_BACKENDS}, got {self.backend!r}")
        for name in ("total_frames", "frames_per_batch", "checkpoint_frames", "workers", "ttc_period"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.async_collection and (self.workers != 1 or self.backend != "process"):
            # with more workers the order their batches arrive in depends on timing: not reproducible
            raise ValueError(
                f"async_collection needs workers=1 and backend='process', got workers={self.workers}, "
                f"backend={self.backend!r}"
            )
        if self.frames_per_batch % self.workers:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of workers ({self.workers})"
            )
        if (self.frames_per_batch // self.workers) % self.ttc_period:
            raise ValueError(
                f"frames_per_batch / workers ({self.frames_per_batch // self.workers}) must be a "
                f"multiple of ttc_period ({self.ttc_period})"
            )
        if self.total_frames % self.frames_per_batch:
            # TorchRL's collector would round the budget up to whole batches, past the progress bar's total
            below = self.total_frames - self.total_frames % self.frames_per_batch
            nearest = f"{below} or {below + self.frames_per_batch}" if below else f"{self.frames_per_batch}"
            raise ValueError(
                f"total_frames must be a whole number of batches (a multiple of frames_per_batch="
                f"{self.frames_per_batch}), got {self.total_frames}: use {nearest}"
            )


@dataclasses.dataclass
class TrainConfig(RunConfig):
    """Every hyperparameter of a DQN training run; each field is a command-line flag of the recipes.

    The agents' hyperparameters (Table 1) are one :class:`AgentSettings` in ``agent``, handed
    whole to ``make_agents``; on the command line they are ``--agent.hidden``, ``--agent.lr``, ...

    Examples:
        >>> cfg = TrainConfig(method="zhu", total_frames=20, episode_length=10, logger="none")
        >>> cfg.run_dir()
        PosixPath('runs/zhu-onramp-s0')
        >>> TrainConfig(agent=AgentSettings(lr=3e-4)).agent.lr
        0.0003
    """

    # DQN collection
    updates_per_frame: float = 1.0  # gradient steps per collected decision
    # collect the next batch in a worker process while the learner updates on this one: the policy
    # acts one batch behind the learner (docs/guide/speed.md); one worker, the process backend
    async_collection: bool = False  # a field here; RunConfig.async_collection is the class default (False)
    warmup_frames: int = 256  # transitions in the buffer before learning starts
    agent: AgentSettings = AgentSettings()  # the DQN agents' hyperparameters (the paper's Table 1)

    def gradient_steps(self) -> int:
        """The gradient steps each agent takes over the budget (a fresh run), as :func:`train` counts them.

        Learning starts after the batch that brings the replay buffer to ``warmup_frames``
        transitions (one per decision), and from that batch on every decision owes
        ``updates_per_frame`` steps; a buffer smaller than the warm-up never starts.

        Examples:
            >>> TrainConfig().gradient_steps()  # 100 episodes: the first 250 decisions only fill the buffer
            41750
            >>> TrainConfig(total_frames=10).gradient_steps()  # under the warm-up: none
            0
        """
        if self.agent.buffer_size < self.warmup_frames or self.frames_per_batch < 1:
            return 0
        batches = self.total_frames // self.frames_per_batch
        first = max(1, -(-self.warmup_frames // self.frames_per_batch))  # the batch whose buffer reaches the warm-up
        owed = self.updates_per_frame * self.frames_per_batch * max(0, batches - first + 1)
        return math.floor(owed + 1e-9)  # the loop's float sum of the same terms, counted down in whole steps

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values.

        A budget in which the agents would take no gradient step (``total_frames`` under the
        warm-up, a replay buffer smaller than it, no updates per decision) is refused with its
        numbers: such a run saves untrained networks that look like trained ones.
        """
        super().validate()
        self.agent.validate()
        if not self.updates_per_frame > 0:
            raise ValueError(f"updates_per_frame must be > 0 (0 takes no gradient step), got {self.updates_per_frame}")
        if self.warmup_frames < 0:
            raise ValueError(f"warmup_frames must be >= 0, got {self.warmup_frames}")
        if self.agent.buffer_size < self.warmup_frames:
            raise ValueError(
                f"agent.buffer_size ({self.agent.buffer_size}) must be >= warmup_frames ({self.warmup_frames}): "
                "learning starts once the replay buffer holds warmup_frames transitions, which this one never does"
            )
        if self.gradient_steps() == 0:
            batch = self.frames_per_batch
            first = max(1, -(-self.warmup_frames // batch))
            least = (first - 1 + math.ceil(1 / (self.updates_per_frame * batch) - 1e-9)) * batch
            raise ValueError(
                f"total_frames={self.total_frames} trains nothing: DQN learning starts once the replay buffer holds "
                f"warmup_frames={self.warmup_frames} transitions (one per decision), so the agents would take no "
                f"gradient step; use total_frames >= {least} or a smaller warmup_frames"
            )


@dataclasses.dataclass(frozen=True)
class PPOSettings:
    """The PPO learners' hyperparameters: networks, GAE, the clipped loss and its updates, written once.

    ``PPOConfig.agent`` holds one (``recipes/saint_ppo.py``'s ``--agent.*`` flags);
    :func:`~saint_torchrl.method.ppo.make_ppo_agents` and :func:`~saint_torchrl.method.ppo.ppo_update`
    take it whole.

    Examples:
        >>> PPOSettings().hidden, PPOSettings(lr=1e-3).lr
        (64, 0.001)
    """

    epochs: int = 10  # passes over each batch
    minibatch_size: int = 64  # decisions per gradient step
    hidden: int = 64  # units of the policy's and the value network's hidden layer
    gamma: float = AgentSettings.gamma  # discount per ACC decision (Table 1, as the DQN agents)
    lmbda: float = 0.95  # GAE's lambda
    lr: float = 3e-4  # Adam learning rate, actor and critic
    clip_epsilon: float = 0.2  # PPO's ratio clip
    entropy_coef: float = 0.01  # weight of the entropy bonus
    critic_coef: float = 1.0  # weight of the value loss
    max_grad_norm: float = 0.5  # gradient clipping per step

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field (as its ``--agent.`` flag) and its allowed values."""
        for name in ("epochs", "minibatch_size", "hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("gamma", "lmbda"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"agent.{name} must be in (0, 1], got {getattr(self, name)}")
        for name in ("lr", "clip_epsilon", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.{name} must be > 0, got {getattr(self, name)}")


@dataclasses.dataclass
class PPOConfig(RunConfig):
    """Every hyperparameter of a PPO training run: the DQN recipe's run fields, PPO's batch and ``agent``.

    Examples:
        >>> PPOConfig(seed=3).run_dir()
        PosixPath('runs/ppo-saint-onramp-s3')
        >>> PPOConfig(agent=PPOSettings(epochs=4)).agent.epochs
        4
    """

    frames_per_batch: int = 840  # decisions per on-policy batch, all workers together (2 episodes)
    agent: PPOSettings = PPOSettings()  # the PPO learners' hyperparameters

    algorithm = "ppo"
    run_prefix = "ppo"

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values."""
        super().validate()
        self.agent.validate()


@dataclasses.dataclass
class PPOLagrangianConfig(PPOConfig):
    """A PPO-Lagrangian run: PPO's fields, the cost's limit and its Lagrange multiplier (OmniSafe's PPOLag).

    The cost is ``cost`` (every run's :class:`CostSettings`); the constraint is its mean episode
    sum at most ``cost_limit`` (:mod:`saint_torchrl.method.lagrangian`).

    Examples:
        >>> PPOLagrangianConfig(seed=3).run_dir()
        PosixPath('runs/ppolag-saint-onramp-s3')
        >>> PPOLagrangianConfig(cost_limit=-1.0).validate()
        Traceback (most recent call last):
        ...
        ValueError: cost_limit must be a number >= 0, got -1.0
    """

    cost_limit: float = DEFAULT_COST_LIMIT  # the mean episode cost allowed (the constraint), >= 0
    lagrangian_init: float = LAGRANGIAN_INIT  # the Lagrange multiplier's initial value, >= 0 (OmniSafe's)
    lagrangian_lr: float = LAGRANGIAN_LR  # the multiplier's Adam learning rate, > 0 (OmniSafe's)

    algorithm = "ppo_lagrangian"
    run_prefix = "ppolag"

    def validate(self) -> None:
        """Raises ``ValueError`` naming the field and its allowed values."""
        super().validate()
        for name in ("cost_limit", "lagrangian_init"):
            value = getattr(self, name)
            if not (finite_number(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if not (finite_number(self.lagrangian_lr) and self.lagrangian_lr > 0):
            raise ValueError(f"lagrangian_lr must be a number > 0, got {self.lagrangian_lr!r}")
