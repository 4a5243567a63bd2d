"""What a reproduction sweep runs: its configuration, and the runs that come out of it.

:class:`SweepPlan` is the configuration of ``recipes/evaluate.py`` (and its command
line); :func:`build_specs` turns it into the :class:`~saint_torchrl.reproduction.sweeps.RunSpec` s
of every selected experiment, checking everything before any simulation;
:func:`points_of` groups finished results by grid point. ``recipes/report.py`` rebuilds
a finished sweep's plan from its ``run_info.json`` with :meth:`SweepPlan.from_dict`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from saint_torchrl.environment.demand import DEFAULT_DRIVER, TrafficDemand
from saint_torchrl.environment.highway import EPISODE_LENGTH, SumoHighwayEnv
from saint_torchrl.method.runs import SETTINGS_BEFORE_THEY_EXISTED
from saint_torchrl.reproduction.evaluation import EVALUATION_METHODS
from saint_torchrl.reproduction.experiments import (
    DECISION_INTERVALS,
    ENTRY_INFLOWS,
    EXIT_INFLOWS,
    EXPERIMENT_NAMES,
    MERGE_INFLOWS,
    OPTIONAL_EXPERIMENTS,
    PENETRATION_RATES,
    TTC_THRESHOLDS,
    Experiment,
    paper_experiments,
)
from saint_torchrl.reproduction.sweeps import SWEEP_BACKENDS, RunSpec

__all__ = ["SweepPlan", "build_specs", "find_checkpoint", "points_of"]

Points = dict[tuple[float, str], list[dict]]


@dataclasses.dataclass
class SweepPlan:
    """Which experiments, methods, grids and agents a reproduction sweep evaluates.

    Examples:
        >>> plan = SweepPlan(experiments=("latency",), runs=2, checkpoint_dir="docs/results")
        >>> [len(specs) for _, specs in build_specs(plan).values()]
        [4]
    """

    # what to run
    experiments: tuple[str, ...] = ("all",)  # names from saint_torchrl.reproduction.experiments, or "all"
    methods: tuple[str, ...] = ("all",)  # keep only these methods in every experiment, or "all"
    runs: int = 10  # runs per point and method (paper: 200)
    workers: int = 0  # processes, one SUMO each; 0 = all cores (Ray with --ray-address: the cluster's CPUs)
    backend: str = "process"  # "process" (a local pool) or "ray" (Ray tasks; pip install -e ".[ray]")
    ray_address: str = ""  # the Ray cluster ("auto", "ray://head:10001"); empty: a local one
    first_seed: int = 10_000  # traffic seed of run 0 (training episodes come from seed 0)
    # the agents
    checkpoint_dir: str = "docs/results"  # holds <agent>-<scenario>-s<seed>-policy.pt or <agent>-<scenario>-s<seed>/
    checkpoint_seed: int = 0  # training seed in the checkpoint names
    checkpoint_seeds: tuple[int, ...] = ()  # several agents: run i evaluates seed i mod their number (empty: one)
    # grids (paper section 5)
    penetration_rates: tuple[float, ...] = PENETRATION_RATES  # shares of equipped vehicles
    merge_inflows: tuple[float, ...] = MERGE_INFLOWS  # veh/h
    exit_inflows: tuple[float, ...] = EXIT_INFLOWS  # veh/h
    entry_inflows: tuple[float, ...] = ENTRY_INFLOWS  # veh/h per arm, the roundabout (roundabout_entry_flow)
    decision_intervals: tuple[float, ...] = DECISION_INTERVALS  # s
    ttc_thresholds: tuple[float, ...] = TTC_THRESHOLDS  # s, the motivation sweep
    # held settings where not swept (the agents' training settings)
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles
    merge_inflow: float = TrafficDemand.merge_inflow  # veh/h
    exit_inflow: float = TrafficDemand.exit_inflow  # veh/h
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    driver: str = DEFAULT_DRIVER  # the human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    # the space-time diagram (Base vs SAINT-ACC, on-ramp)
    spacetime: bool = True  # draw it (two extra episodes)
    spacetime_penetration_rate: float = 0.8  # share of equipped vehicles in SAINT-ACC's panel
    spacetime_seed: int = 10_000  # traffic seed of both panels
    # output
    out_dir: str = "results/paper"  # results.jsonl, summary.csv, gains.csv, figures/, run_info.json
    progress: bool = True  # show a progress bar with an ETA (drawn by the recipe)
    summarize_only: bool = False  # no new runs: statistics and figures of the runs already done (no space-time)

    @classmethod
    def from_dict(cls, saved: dict) -> SweepPlan:
        """A plan from its ``dataclasses.asdict`` (JSON turns tuples into lists; unknown keys are refused)."""
        names = {field.name for field in dataclasses.fields(cls)}
        unknown = set(saved) - names
        if unknown:
            raise ValueError(f"not fields of SweepPlan: {sorted(unknown)}")
        values: dict[str, Any] = {
            key: tuple(value) if isinstance(value, list) else value for key, value in saved.items()
        }
        for key, old in SETTINGS_BEFORE_THEY_EXISTED.items():  # a sweep recorded before a setting used its old value
            if key in names:
                values.setdefault(key, old)
        return cls(**values)

    def training_seeds(self) -> tuple[int, ...]:
        """The training seeds whose agents are evaluated (run ``i`` uses seed ``i`` mod their number)."""
        seeds = self.checkpoint_seeds or (self.checkpoint_seed,)
        if len(set(seeds)) != len(seeds) or any(not isinstance(s, int) or s < 0 for s in seeds):
            raise ValueError(f"checkpoint_seeds must be distinct non-negative integers, got {seeds}")
        return tuple(seeds)

    def selected(self) -> list[str]:
        """The experiments to run: "all" is the paper's; optional ones run when named (also beside "all")."""
        known = (*EXPERIMENT_NAMES, *OPTIONAL_EXPERIMENTS)
        unknown = set(self.experiments) - {"all", *known}
        if unknown:
            raise ValueError(f"experiments must be among {known} or 'all', got {sorted(unknown)}")
        if "all" in self.experiments:
            return [*EXPERIMENT_NAMES, *(name for name in self.experiments if name in OPTIONAL_EXPERIMENTS)]
        return list(self.experiments)

    def keep_methods(self, experiment: Experiment) -> Experiment | None:
        unknown = set(self.methods) - {"all", *EVALUATION_METHODS}
        if unknown:
            raise ValueError(f"methods must be among {EVALUATION_METHODS} or 'all', got {sorted(unknown)}")
        if "all" in self.methods:
            return experiment
        methods = tuple(m for m in experiment.methods if m in self.methods)
        if not methods and "all" in self.experiments:
            return None  # "all experiments" means those that evaluate one of these methods
        if not methods:
            raise ValueError(
                f"methods={self.methods} leaves experiment {experiment.name!r} (methods "
                f"{experiment.methods}) with none; drop it from experiments"
            )
        return dataclasses.replace(experiment, methods=methods)


def find_checkpoint(plan: SweepPlan, agent: str, scenario: str, seed: int | None = None) -> Path:
    """The policy file of ``agent`` (``"saint"``, ``"zhu"``) for ``scenario`` in the plan's folder.

    Args:
        seed: the training seed (default: the plan's first).
    """
    seed = plan.training_seeds()[0] if seed is None else seed
    stem = f"{agent}-{scenario}-s{seed}"
    candidates = [Path(plan.checkpoint_dir) / f"{stem}-policy.pt", Path(plan.checkpoint_dir) / stem / "policy.pt"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(
        f"no {agent} checkpoint for the {scenario} in {plan.checkpoint_dir} (looked for "
        f"{', '.join(str(c) for c in candidates)}); train one with "
        f"`python recipes/saint_acc.py --method {agent} --scenario {scenario} --seed {seed}`"
    )


def build_specs(plan: SweepPlan) -> dict[str, tuple[Experiment, list[RunSpec]]]:
    """experiment name -> (Experiment, its RunSpecs); raises on any bad setting, simulating nothing."""
    experiments = paper_experiments(
        penetration_rates=plan.penetration_rates,
        merge_inflows=plan.merge_inflows,
        exit_inflows=plan.exit_inflows,
        entry_inflows=plan.entry_inflows,
        decision_intervals=plan.decision_intervals,
        ttc_thresholds=plan.ttc_thresholds,
        penetration_rate=plan.penetration_rate,
        merge_inflow=plan.merge_inflow,
        exit_inflow=plan.exit_inflow,
        episode_length=plan.episode_length,
        driver=plan.driver,
    )
    if plan.workers < 0:
        raise ValueError(f"workers must be >= 0 (0: all cores), got {plan.workers}")
    if plan.backend not in SWEEP_BACKENDS:
        raise ValueError(f"backend must be one of {SWEEP_BACKENDS}, got {plan.backend!r}")
    built = {}
    for name in plan.selected():
        experiment = plan.keep_methods(experiments[name])
        if experiment is None:
            continue
        experiment.validate(plan.runs)
        checkpoints = {
            agent: [str(find_checkpoint(plan, agent, scenario, seed)) for seed in plan.training_seeds()]
            for agent, scenario in experiment.checkpoints_needed()
        }
        specs = experiment.run_specs(plan.runs, checkpoints, first_seed=plan.first_seed)
        _check_env_settings(name, specs)
        built[name] = (experiment, specs)
    if not built:
        raise ValueError(f"methods={plan.methods} leaves no experiment to run")
    return built


def _check_env_settings(experiment: str, specs: Sequence[RunSpec]) -> None:
    """Every distinct env setting of the experiment, checked by the env itself (no SUMO starts)."""
    distinct = {tuple(sorted({**spec.env_kwargs(), "seed": 0}.items())) for spec in specs}
    for settings in distinct:
        try:
            SumoHighwayEnv(**dict(settings)).close()
        except ValueError as error:
            raise ValueError(f"{experiment}: {error}") from None


def points_of(specs: Sequence[RunSpec], rows: dict[str, dict]) -> Points:
    """(x, method) -> the rows of that point's finished runs, in run order."""
    points: Points = {}
    for spec in specs:
        if spec.run_id in rows:
            points.setdefault((spec.x, spec.method), []).append(rows[spec.run_id])
    return points
