"""The paper's experiments as data: which methods run at which grid points.

An :class:`Experiment` varies one setting (``x``) over a list of values with every
other setting held; each of its points is evaluated for several methods on the same
``runs`` traffic seeds (run ``i`` of every method and point uses seed
``first_seed + i``). :func:`paper_experiments` builds the paper's section-3 and
section-5 experiments; :class:`~saint_torchrl.reproduction.sweeps.RunSpec` s come out of
:meth:`Experiment.run_specs`.

=======================  ============  =============================  ========================================
 name                     scenario      x                              methods
=======================  ============  =============================  ========================================
 penetration_on           onramp        penetration rate               base, zhu, saint, ablation(s)
 penetration_off          offramp       penetration rate               base, zhu, saint, ablation(s)
 merging                  onramp        merging inflow (veh/h)         base, zhu, saint
 exiting                  offramp       exiting inflow (veh/h)         base, zhu, saint
 interval                 onramp        decision interval (s)          saint
 motivation               onramp        constant TTC* (s)              fixed
 latency                  onramp        (none)                         zhu, saint
 algorithms               onramp        penetration rate (20, 80 %)    zhu, saint, ppo (optional: DQN vs PPO)
 roundabout_entry_flow    roundabout    entry flow (veh/h per arm)     base, zhu, saint (optional)
=======================  ============  =============================  ========================================

"ablation(s)": ``ablation`` (SAINT-ACC's ACC agent under TTC* = 4 s, substituted at
evaluation) and, unless ``trained_ablation=False``, ``ablation_trained`` (an ACC agent
trained with TTC* held at 4 s, ``recipes/train_seeds.py --methods ablation_trained``).

Agents of one's own (``SweepPlan.agent``, :func:`~saint_torchrl.reproduction.plan.build_specs`'s
``policies``) are methods of their own, named by their owner: an :class:`Experiment` lists
them in ``agents`` (and ``methods``) and evaluates each from its own checkpoint, or from a
Python policy. They join the experiments that evaluate ``saint`` (:func:`joins`): SAINT-ACC's
place, on the same seeds as Base, Zhu and SAINT-ACC.

The roundabout experiment (the paper's section 4.1 and its roundabout figure, which
shows the mean speed of SAINT-ACC over Base there) runs only when named, like
``algorithms``: it needs agents trained on the roundabout
(``recipes/train_seeds.py --scenarios roundabout``), which "all" must not require.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from saint_torchrl.environment.actions import MAX_TTC_THRESHOLD
from saint_torchrl.environment.conditions import EPISODE_LENGTH, STEP_LENGTH
from saint_torchrl.environment.demand import MAX_LANE_FLOW, TrafficDemand
from saint_torchrl.environment.scenarios import SCENARIO_KINDS
from saint_torchrl.environment.vehicles import DEFAULT_ACC, DEFAULT_DRIVER
from saint_torchrl.reproduction.sweep_plan import (  # the grids and names, torch-free for --help; re-exported here
    DECISION_INTERVALS,
    ENTRY_INFLOWS,
    EVALUATION_METHODS,
    EXIT_INFLOWS,
    EXPERIMENT_NAMES,
    MERGE_INFLOWS,
    OPTIONAL_EXPERIMENTS,
    PENETRATION_RATES,
    TTC_THRESHOLDS,
)
from saint_torchrl.reproduction.sweeps import RunSpec

__all__ = [
    "Experiment",
    "joins",
    "paper_experiments",
    "EXPERIMENT_NAMES",
    "OPTIONAL_EXPERIMENTS",
    "X_FIELDS",
    "CHECKPOINT_METHOD",
    "PENETRATION_RATES",
    "MERGE_INFLOWS",
    "EXIT_INFLOWS",
    "ENTRY_INFLOWS",
    "DECISION_INTERVALS",
    "TTC_THRESHOLDS",
]

# the swept setting -> (label, allowed range, unit)
X_FIELDS = {
    "penetration_rate": ("penetration rate", (0.0, 1.0), ""),
    "merge_inflow": ("merging inflow", (0.0, MAX_LANE_FLOW), "veh/h"),
    "exit_inflow": ("exiting inflow", (0.0, 3 * MAX_LANE_FLOW), "veh/h"),
    "entry_inflow": ("entry flow", (0.0, MAX_LANE_FLOW), "veh/h per arm"),
    "decision_interval": ("update interval", (0.1, 60.0), "s"),
    "ttc_threshold": ("TTC*", (0.0, MAX_TTC_THRESHOLD), "s"),
    "point": ("", (0.0, 0.0), ""),
}
# the trained agent each method evaluates (None: no checkpoint)
CHECKPOINT_METHOD = {
    "ppo": "ppo",
    "base": None,
    "random": None,
    "zhu": "zhu",
    "saint": "saint",
    "ablation": "saint",
    "ablation_trained": "ablation_trained",
    "fixed": "saint",
    "saint_drac": "saint_drac",
}
ALGORITHM_RATES = (0.2, 0.8)  # penetration rates of the DQN-vs-PPO comparison


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One sweep: ``x`` takes each of ``values``; ``settings`` holds everything else.

    Args:
        name: identifies the experiment in results and figure names.
        scenario: ``"onramp"``, ``"offramp"`` or ``"roundabout"`` (catalogue names).
        x: the swept setting, a key of :data:`X_FIELDS`.
        values: the grid of ``x``.
        methods: evaluation methods (``EVALUATION_METHODS`` of
            :mod:`saint_torchrl.reproduction.sweep_plan`, played by :mod:`saint_torchrl.reproduction.evaluation`).
        settings: env settings held fixed (penetration_rate, merge_inflow, exit_inflow,
            entry_inflow, decision_interval, episode_length, mainline_inflow).
        keep_latencies: store every decision's latency (the latency CDF).
        agents: the agents of one's own among ``methods`` (named by their owner, not
            methods of the harness): each runs its own checkpoint (``checkpoints[name]``)
            or Python policy.

    Examples:
        >>> exp = Experiment("pr", "onramp", "penetration_rate", (0.2, 0.8), ("base", "random"))
        >>> exp.validate(runs=2)
        >>> len(exp.run_specs(runs=2, checkpoints={}))  # 2 runs x 2 points x 2 methods
        8
    """

    name: str
    scenario: str
    x: str
    values: tuple[float, ...]
    methods: tuple[str, ...]
    settings: dict = dataclasses.field(default_factory=dict)
    keep_latencies: bool = False
    agents: tuple[str, ...] = ()

    def validate(self, runs: int) -> None:
        """Raises ``ValueError`` naming the bad field; called before any simulation."""
        if self.scenario not in SCENARIO_KINDS:
            raise ValueError(f"{self.name}: scenario must be one of {SCENARIO_KINDS}, got {self.scenario!r}")
        if self.x not in X_FIELDS:
            raise ValueError(f"{self.name}: x must be one of {sorted(X_FIELDS)}, got {self.x!r}")
        if not self.values:
            raise ValueError(f"{self.name}: the grid of {self.x} is empty")
        _, (low, high), unit = X_FIELDS[self.x]
        for value in self.values:
            if self.x == "point":
                continue
            # a penetration of 0 is Base: equipped methods need some equipped vehicles
            inside = low < value <= high if self.x == "penetration_rate" else low <= value <= high
            if not inside:
                bracket = "(" if self.x == "penetration_rate" else "["
                raise ValueError(
                    f"{self.name}: every {self.x} must be in {bracket}{low:g}, {high:g}] {unit}, got {value}"
                )
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"{self.name}: the grid of {self.x} repeats a value: {self.values}")
        unknown = set(self.methods) - set(EVALUATION_METHODS) - set(self.agents)
        if not self.methods or unknown:
            raise ValueError(
                f"{self.name}: methods must be a non-empty subset of {EVALUATION_METHODS} (and the agents "
                f"{self.agents}), got {self.methods}"
            )
        if set(self.agents) - set(self.methods) or set(self.agents) & set(EVALUATION_METHODS):
            raise ValueError(f"{self.name}: agents {self.agents} must be among methods and no method of the harness")
        if (self.x == "ttc_threshold") != (self.methods == ("fixed",)):
            raise ValueError(
                f"{self.name}: a sweep of ttc_threshold evaluates method 'fixed' only, and 'fixed' "
                f"needs a ttc_threshold sweep"
            )
        if not isinstance(runs, int) or not 1 <= runs <= 100_000:
            raise ValueError(f"runs must be an integer in [1, 100000], got {runs!r}")

    def checkpoints_needed(self) -> set[tuple[str, str]]:
        """(agent, scenario) pairs whose trained checkpoints (in the plan's folder) this experiment evaluates.

        One's own agents bring their own (``run_specs``' ``checkpoints[name]``).
        """
        return {
            (CHECKPOINT_METHOD[m], self.scenario) for m in self.methods if m not in self.agents and CHECKPOINT_METHOD[m]
        }

    def run_specs(
        self, runs: int, checkpoints: dict[str, str | Sequence[str] | None], *, first_seed: int = 10_000
    ) -> list[RunSpec]:
        """Every run of the experiment, run-major (run 0 of every point first).

        Args:
            runs: runs per point and method.
            checkpoints: agent (``"saint"``, ``"zhu"``) -> checkpoint path for this scenario,
                or several (agents of several training seeds): run ``i`` of every point
                evaluates the ``i mod n``-th, so every agent meets the same traffic seeds.
                One's own agents are keyed by their names; ``None`` (a Python policy, no
                file) leaves the spec's checkpoint for the caller to set.
            first_seed: traffic seed of run 0 (training uses seed 0's episodes; these differ).
        """
        specs = []
        for run in range(runs):
            for value in self.values:
                for method in self.methods:
                    settings = {**self.settings}
                    if self.x != "point":
                        settings[self.x] = value
                    agent = method if method in self.agents else CHECKPOINT_METHOD[method]
                    paths = checkpoints[agent] if agent else None  # one's own Python policy: None
                    specs.append(
                        RunSpec.make(
                            experiment=self.name,
                            method=method,
                            scenario=self.scenario,
                            x=value,
                            run=run,
                            seed=first_seed + run,
                            checkpoint=_nth(paths, run) if paths else None,
                            keep_latencies=self.keep_latencies,
                            **settings,
                        )
                    )
        return specs


def joins(experiment: Experiment, scenario: str | None, *, named: bool = False) -> bool:
    """Whether an agent of one's own, trained on ``scenario``, joins ``experiment``.

    It joins the experiments that evaluate ``saint`` (it takes SAINT-ACC's place beside
    Base and Zhu; ``motivation``, a constant-TTC* sweep of SAINT-ACC's ACC agent, is not
    one): under "all" those on its training scenario (``None``, a Python policy with no
    training scenario: every one), and an experiment named in the plan whatever its
    scenario.

    Examples:
        >>> experiments = paper_experiments()
        >>> [name for name, e in experiments.items() if joins(e, "offramp")]
        ['penetration_off', 'exiting']
        >>> joins(experiments["merging"], "offramp", named=True), joins(experiments["motivation"], None)
        (True, False)
    """
    if "saint" not in experiment.methods:
        return False
    return named or scenario is None or scenario == experiment.scenario


def _nth(paths: str | Sequence[str], run: int) -> str:
    """The checkpoint run ``run`` evaluates: the only one, or the ``run mod n``-th."""
    return paths if isinstance(paths, str) else paths[run % len(paths)]


def paper_experiments(
    *,
    penetration_rates: Sequence[float] = PENETRATION_RATES,
    merge_inflows: Sequence[float] = MERGE_INFLOWS,
    exit_inflows: Sequence[float] = EXIT_INFLOWS,
    entry_inflows: Sequence[float] = ENTRY_INFLOWS,
    decision_intervals: Sequence[float] = DECISION_INTERVALS,
    ttc_thresholds: Sequence[float] = TTC_THRESHOLDS,
    penetration_rate: float = TrafficDemand.penetration_rate,
    merge_inflow: float = TrafficDemand.merge_inflow,
    exit_inflow: float = TrafficDemand.exit_inflow,
    episode_length: float = EPISODE_LENGTH,
    driver: str = DEFAULT_DRIVER,
    acc_vehicle: str = DEFAULT_ACC,
    step_length: float = STEP_LENGTH,
    trained_ablation: bool = True,
) -> dict[str, Experiment]:
    """The paper's experiments (see the module table), with their grids as arguments.

    Args:
        penetration_rates: grid of the penetration sweeps (paper: 5-80 %).
        merge_inflows: grid of the merging-inflow sweep, veh/h (paper: up to 2000).
        exit_inflows: grid of the exiting-inflow sweep, veh/h (paper: up to 2000).
        entry_inflows: grid of the roundabout's entry-flow sweep, veh/h per arm.
        decision_intervals: grid of the update-interval sweep, s (paper: 1-10).
        ttc_thresholds: grid of the motivation sweep, s (paper: 0-10).
        penetration_rate: held value where not swept (the agents are trained at it).
        merge_inflow: held value where not swept, veh/h (the agents are trained at it).
        exit_inflow: held value where not swept, veh/h (the agents are trained at it).
        episode_length: s per run (paper: 7 min).
        driver: the human drivers' calibration (a preset of ``DRIVER_PRESETS``).
        acc_vehicle: the equipped vehicle (a preset of ``ACC_PRESETS``).
        step_length: s, SUMO's step.
        trained_ablation: the penetration sweeps also evaluate ``ablation_trained``.
    """
    held = {"episode_length": episode_length, "driver": driver, "acc_vehicle": acc_vehicle, "step_length": step_length}
    on = {**held, "merge_inflow": merge_inflow}
    off = {**held, "exit_inflow": exit_inflow}
    comparison = ("base", "zhu", "saint")
    ablations = ("ablation", "ablation_trained") if trained_ablation else ("ablation",)
    experiments = [
        Experiment(
            "penetration_on", "onramp", "penetration_rate", tuple(penetration_rates), (*comparison, *ablations), on
        ),
        Experiment(
            "penetration_off", "offramp", "penetration_rate", tuple(penetration_rates), (*comparison, *ablations), off
        ),
        Experiment(
            "merging",
            "onramp",
            "merge_inflow",
            tuple(merge_inflows),
            comparison,
            {**held, "penetration_rate": penetration_rate},
        ),
        Experiment(
            "exiting",
            "offramp",
            "exit_inflow",
            tuple(exit_inflows),
            comparison,
            {**held, "penetration_rate": penetration_rate},
        ),
        Experiment(
            "interval",
            "onramp",
            "decision_interval",
            tuple(decision_intervals),
            ("saint",),
            {**on, "penetration_rate": penetration_rate},
        ),
        Experiment(
            "motivation",
            "onramp",
            "ttc_threshold",
            tuple(ttc_thresholds),
            ("fixed",),
            {**on, "penetration_rate": penetration_rate},
        ),
        Experiment(
            "latency",
            "onramp",
            "point",
            (0.0,),
            ("zhu", "saint"),
            {**on, "penetration_rate": penetration_rate},
            keep_latencies=True,
        ),
        # not the paper's: DQN against PPO for the same agents (run by name, not by "all")
        Experiment("algorithms", "onramp", "penetration_rate", ALGORITHM_RATES, ("zhu", "saint", "ppo"), on),
        # the paper's roundabout (section 4.1): Base, Zhu and SAINT-ACC at the default penetration
        Experiment(
            "roundabout_entry_flow",
            "roundabout",
            "entry_inflow",
            tuple(entry_inflows),
            comparison,
            {**held, "penetration_rate": penetration_rate},
        ),
    ]
    return {experiment.name: experiment for experiment in experiments}
