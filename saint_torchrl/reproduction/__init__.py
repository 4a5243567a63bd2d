"""The reproduction layer: the paper's experiments, sweeps, statistics, figures and claims.

It imports the environment and method layers; the recipes import it.

| module | job |
|---|---|
| ``evaluation`` | the one episode loop, greedy paired-seed episodes and their metrics, each method's greedy policy |
| ``experiments`` | the paper's experiments as data: grids, methods, held settings |
| ``sweeps`` | ``RunSpec`` (one episode, identified by a hash), parallel resumable runs |
| ``results_file`` | the streamed results file, its lock, the failed runs |
| ``ray_backend`` | the sweep's runs as Ray tasks (the ``ray`` extra): same rows, same resume |
| ``plan`` | the specs a ``SweepPlan`` builds |
| ``pipeline`` | ``run_plan``: sweep, summary, gains, figures, run info |
| ``settings`` | ``SweepPlan`` (the sweep's configuration), the grids, torch-free |
| ``bootstrap`` | bootstrap CIs per point and paired gains |
| ``ranks`` | Spearman's rank correlation (the calibration recipes' checks) |
| ``verdicts`` | a claim's verdict: its classes, its sentence and the mechanical rule |
| ``claims`` | the paper's claims as data, our number and verdict for each |
| ``claims_report`` | every claim judged over a sweep's results, the claims table, the tally |
| ``readings_matrix`` | the central claims' verdicts under each committed sweep's readings |
| ``safety_report`` | safety at speed: the surrogate measures per method, one method against another, a figure |
| ``power`` | what settling a gain would take: variance components, power, the cheapest design |
| ``adaptation`` | how much trained agents adapt: the modal action's share, I(traffic; action) with a null |
| ``markdown_blocks`` | the generated blocks of a Markdown page, replaced in place (torch-free) |
| ``figures`` | one PNG per paper figure, latency CDF, space-time diagram |
| ``trajectories`` | per-vehicle mainline positions over an episode |
| ``studies`` | the studies' library: a fixed-policy episode recorded, R_TTC scored, a grid in one pool and CSV |

``figures`` needs matplotlib (the ``harness`` extra); it is not imported here. The names
below are imported from their modules when first used (PEP 562), so that
``recipes/evaluate.py --help`` (``reproduction.sweep_plan``) does not load torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saint_torchrl._lazy import lazy_exports

if TYPE_CHECKING:  # the same names, for type checkers and import-linter; at run time see _MODULES
    from saint_torchrl.reproduction.evaluation import (
        COST_METRICS,
        EVALUATION_METHODS,
        METRICS,
        SEVERITY_METRICS,
        SURROGATE_GROUP_METRICS,
        SURROGATE_METRICS,
        ConstantActions,
        RandomActions,
        base_policy,
        evaluate,
        make_policy,
        play_episode,
        run_episode,
    )
    from saint_torchrl.reproduction.experiments import Experiment, paper_experiments
    from saint_torchrl.reproduction.plan import build_specs, points_of
    from saint_torchrl.reproduction.results_file import load_results
    from saint_torchrl.reproduction.sweep_plan import SweepPlan
    from saint_torchrl.reproduction.sweeps import RunSpec, run_sweep

__all__ = [
    "COST_METRICS",
    "EVALUATION_METHODS",
    "METRICS",
    "SEVERITY_METRICS",
    "SURROGATE_GROUP_METRICS",
    "SURROGATE_METRICS",
    "ConstantActions",
    "Experiment",
    "RandomActions",
    "RunSpec",
    "SweepPlan",
    "base_policy",
    "build_specs",
    "evaluate",
    "load_results",
    "make_policy",
    "paper_experiments",
    "play_episode",
    "points_of",
    "run_episode",
    "run_sweep",
]

# module -> the names imported from it on first use (the TYPE_CHECKING imports above, as data)
_MODULES = {
    "saint_torchrl.reproduction.evaluation": (
        "COST_METRICS",
        "EVALUATION_METHODS",
        "METRICS",
        "SEVERITY_METRICS",
        "SURROGATE_GROUP_METRICS",
        "SURROGATE_METRICS",
        "ConstantActions",
        "RandomActions",
        "base_policy",
        "evaluate",
        "make_policy",
        "play_episode",
        "run_episode",
    ),
    "saint_torchrl.reproduction.experiments": ("Experiment", "paper_experiments"),
    "saint_torchrl.reproduction.plan": ("build_specs", "points_of"),
    "saint_torchrl.reproduction.sweep_plan": ("SweepPlan",),
    "saint_torchrl.reproduction.results_file": ("load_results",),
    "saint_torchrl.reproduction.sweeps": ("RunSpec", "run_sweep"),
}
_EXPORTS, __getattr__, __dir__ = lazy_exports(__name__, globals(), _MODULES)
