"""The settings of a reproduction sweep: :class:`SweepPlan`, the paper's grids and the names it checks, torch-free.

:class:`SweepPlan` is ``recipes/evaluate.py``'s command line (and ``recipes/report.py``
rebuilds a finished sweep's plan with :meth:`SweepPlan.from_dict`); nothing here imports
torch, so ``--help`` costs no torch import. The modules of use re-export what is written
here: ``reproduction.plan`` :class:`SweepPlan` (and builds its runs, ``build_specs``),
``reproduction.experiments`` the grids and the experiments' names, ``reproduction.evaluation``
:data:`EVALUATION_METHODS`.

Examples:
    >>> SweepPlan(experiments=("all", "algorithms")).selected()[-2:]
    ['latency', 'algorithms']
    >>> SweepPlan(checkpoint_seeds=(0, 0)).training_seeds()
    Traceback (most recent call last):
    ...
    ValueError: checkpoint_seeds must be distinct non-negative integers, got (0, 0)
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from saint_torchrl.environment.conditions import EPISODE_LENGTH, STEP_LENGTH
from saint_torchrl.environment.demand import TrafficDemand
from saint_torchrl.environment.vehicles import DEFAULT_ACC, DEFAULT_DRIVER
from saint_torchrl.method.marl_settings import MARL_ALGORITHMS
from saint_torchrl.method.training_configs import SETTINGS_BEFORE_THEY_EXISTED

__all__ = [
    "CURRENT_AGENTS",
    "DECISION_INTERVALS",
    "ENTRY_INFLOWS",
    "EVALUATION_METHODS",
    "EXIT_INFLOWS",
    "EXPERIMENT_NAMES",
    "MERGE_INFLOWS",
    "METHOD_LABELS",
    "OPTIONAL_EXPERIMENTS",
    "PENETRATION_RATES",
    "TTC_THRESHOLDS",
    "AgentsStudy",
    "SweepPlan",
    "check_agent_name",
    "trained_label",
]

# the methods the harness evaluates greedily (reproduction.evaluation.make_policy builds each)
EVALUATION_METHODS = ("base", "zhu", "saint", "ablation", "ablation_trained", "fixed", "random", "ppo", "saint_drac")
# the paper's experiments ("all"); OPTIONAL_EXPERIMENTS run only when named (reproduction.experiments)
EXPERIMENT_NAMES = ("penetration_on", "penetration_off", "merging", "exiting", "interval", "motivation", "latency")
OPTIONAL_EXPERIMENTS = ("algorithms", "roundabout_entry_flow")
# the grids of the paper's sweeps (section 5)
PENETRATION_RATES = (0.05, 0.1, 0.2, 0.4, 0.8)
MERGE_INFLOWS = (200.0, 600.0, 1000.0, 1400.0, 1800.0)
EXIT_INFLOWS = (400.0, 800.0, 1200.0, 1600.0, 2000.0)
# veh/h per arm: light to saturated (the four entries saturate together at ~600, docs/roundabout.md)
ENTRY_INFLOWS = (200.0, 400.0, 600.0, 800.0, 1000.0)
DECISION_INTERVALS = (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)
# s, every whole second of the paper's 0-10 s, the TTC* grid's range (environment.actions.MAX_TTC_THRESHOLD,
# not imported: it loads torch; tests/reproduction/test_settings.py checks the two agree)
TTC_THRESHOLDS = tuple(float(t) for t in range(11))
# the agents of the current report (REPRODUCTION.md), trained under today's defaults (iso-time-gap ACC,
# segment_delay R_e): on-ramp and off-ramp ones, the roundabout's as they finish; the previous
# report's (every scenario) are in docs/results/paper-regime-event, the first agents in docs/results
CURRENT_AGENTS = "docs/results/iso-time-gap-segment-delay"
# each method's name in tables and figures (reproduction.figures colours them)
METHOD_LABELS = {
    "base": "Base",
    "zhu": "Zhu",
    "saint": "SAINT-ACC",
    "ablation": "SAINT ACC agent, TTC* = 4 s",
    "ablation_trained": "ACC agent trained at TTC* = 4 s",
    "fixed": "fixed TTC*",
    "random": "random",
    "ppo": "SAINT-ACC (PPO)",
    "saint_drac": "SAINT-ACC (DRAC)",
}
_AGENT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.+-]*")


def check_agent_name(name: str) -> None:
    """Raises ``ValueError`` unless ``name`` can label an agent of one's own in results and tables.

    A name starts with a letter, holds letters, digits and ``_.+-``, and is neither a method
    of the harness (:data:`EVALUATION_METHODS`) nor ``"all"``.

    Examples:
        >>> check_agent_name("mine-v2")
        >>> check_agent_name("zhu")
        Traceback (most recent call last):
        ...
        ValueError: an agent's name must not be a method of the harness ('base', 'zhu', 'saint', 'ablation', \
'ablation_trained', 'fixed', 'random', 'ppo', 'saint_drac') or 'all', got 'zhu'
    """
    if not isinstance(name, str) or not _AGENT_NAME.fullmatch(name):
        raise ValueError(f"an agent's name starts with a letter and holds letters, digits and _.+- only, got {name!r}")
    if name in (*EVALUATION_METHODS, "all"):
        raise ValueError(
            f"an agent's name must not be a method of the harness {EVALUATION_METHODS} or 'all', got {name!r}"
        )


def trained_label(method: str, algorithm: str = "dqn") -> str:
    """What a trained run is, from its saved config's ``method`` and ``algorithm``.

    Examples:
        >>> trained_label("saint"), trained_label("saint", "ppo"), trained_label("zhu", "ppo_lagrangian")
        ('SAINT-ACC', 'SAINT-ACC (PPO)', 'Zhu (PPO-Lagrangian)')
        >>> trained_label("saint", "mappo")  # every equipped vehicle its own agent, on the per-vehicle R_ACC
        'MAPPO (R_ACC per vehicle)'
    """
    if algorithm in MARL_ALGORITHMS:
        reward = {"saint": "R_ACC", "zhu": "Zhu's reward"}.get(method, method)
        return f"{algorithm.upper()} ({reward} per vehicle)"
    label = METHOD_LABELS.get(method, method)
    names = {"ppo_lagrangian": "PPO-Lagrangian"}  # the others read well in capitals
    return label if algorithm == "dqn" else f"{label} ({names.get(algorithm, algorithm.upper())})"


@dataclasses.dataclass
class SweepPlan:
    """Which experiments, methods, grids and agents a reproduction sweep evaluates.

    The harness's agents come from ``checkpoint_dir`` (default: the current report's,
    :data:`CURRENT_AGENTS`); ``agent`` adds agents of one's own, each a method named by its
    owner (``reproduction.plan``, docs/evaluate_your_agent.md).

    Examples:
        >>> from saint_torchrl.reproduction.plan import build_specs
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
    checkpoint_dir: str = CURRENT_AGENTS  # holds <agent>-<scenario>-s<seed>-policy.pt or <agent>-<scenario>-s<seed>/
    checkpoint_seed: int = 0  # training seed in the checkpoint names
    checkpoint_seeds: tuple[int, ...] = ()  # several agents: run i evaluates seed i mod their number (empty: one)
    trained_ablation: bool = True  # penetration sweeps also run ablation_trained (TTC* held at 4 s in training)
    agent: tuple[str, ...] = ()  # your agents NAME=PATH, a method each ({seed} in PATH: one per checkpoint_seeds)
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
    acc_vehicle: str = DEFAULT_ACC  # the equipped vehicle: a preset of ACC_PRESETS (docs/acc_collisions.md)
    step_length: float = STEP_LENGTH  # s, SUMO's step (docs/step_length.md)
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

    def own_agents(self) -> dict[str, str]:
        """Your agents from ``agent`` (``NAME=PATH`` each): name -> path; checks the names, reads no file."""
        agents: dict[str, str] = {}
        for entry in self.agent:
            name, equals, path = (part.strip() for part in str(entry).partition("="))
            if not equals or not name or not path:
                raise ValueError(f"agent must be NAME=PATH (e.g. mine=runs/x/policy.pt), got {entry!r}")
            check_agent_name(name)
            if name in agents:
                raise ValueError(f"agent names must be distinct: {name!r} is given twice")
            agents[name] = path
        return agents


@dataclasses.dataclass
class AgentsStudy:
    """A study that evaluates agents of its own beside the report's on the penetration grid.

    The fields ``studies/constrained.py`` and ``studies/multi_agent.py`` share (each
    subclasses it with its agents, pages and tables). :meth:`plan` is their sweep: the
    ``penetration_on`` experiment, every agent's training seed ``i mod n`` playing run ``i``
    beside the harness's ``methods``, resumable in ``out_dir``.

    Examples:
        >>> study = AgentsStudy(agent=("mine=runs/mine-s{seed}/policy.pt",), checkpoint_seeds=(0, 1))
        >>> plan = study.plan()
        >>> plan.experiments, plan.methods, plan.checkpoint_seeds, plan.penetration_rates
        (('penetration_on',), ('base', 'zhu', 'saint'), (0, 1), (0.2, 0.8))
    """

    agent: tuple[str, ...] = ()  # the trained agents, NAME=PATH, {seed} for each of checkpoint_seeds
    methods: tuple[str, ...] = ("base", "zhu", "saint")  # the harness's methods beside them (the report's agents)
    checkpoint_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  # training seeds: run i plays the agent of seed i mod n
    penetration_rates: tuple[float, ...] = (0.2, 0.8)  # the points (shares of equipped vehicles)
    runs: int = 40  # paired runs per point and method
    episode_length: float = EPISODE_LENGTH  # s (paper: 7 min)
    workers: int = 2  # processes, one SUMO each; 0 = all cores
    out_dir: str = "results/agents-study"  # the sweep's results.jsonl, summary.csv, run_info.json
    markdown: str = ""  # the page whose blocks are filled
    figure: str = ""  # speed against episode cost, a point per agent
    summarize_only: bool = False  # no new runs: the tables and figure of the runs already done

    def plan(self) -> SweepPlan:
        """The sweep: ``penetration_on`` at ``penetration_rates`` for ``agent`` beside ``methods``."""
        return SweepPlan(
            experiments=("penetration_on",),
            methods=self.methods,
            runs=self.runs,
            workers=self.workers,
            checkpoint_seeds=self.checkpoint_seeds,
            trained_ablation=False,
            agent=self.agent,
            penetration_rates=self.penetration_rates,
            episode_length=self.episode_length,
            spacetime=False,
            out_dir=self.out_dir,
            summarize_only=self.summarize_only,
        )
