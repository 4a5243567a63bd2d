"""The reproduction layer: the paper's experiments, sweeps, statistics, figures and claims.

It imports the environment and method layers; the recipes import it.

==============  ==================================================================
 module          job
==============  ==================================================================
 evaluation      the one episode loop, greedy paired-seed episodes and their
                 metrics, each method's greedy policy
 experiments     the paper's experiments as data: grids, methods, held settings
 sweeps          ``RunSpec`` (one episode, identified by a hash), the streamed
                 results file, parallel resumable runs
 plan            ``SweepPlan`` (the sweep's configuration) and the specs it builds
 bootstrap       bootstrap CIs per point and paired gains
 ranks           Spearman's rank correlation (the calibration recipes' checks)
 claims          the paper's claims as data, their verdicts, the claims table
 figures         one PNG per paper figure, latency CDF, space-time diagram
 trajectories    per-vehicle mainline positions over an episode
==============  ==================================================================

``figures`` needs matplotlib (the ``harness`` extra); it is not imported here.
"""

from __future__ import annotations

from saint_torchrl.reproduction.evaluation import (
    EVALUATION_METHODS,
    METRICS,
    ConstantActions,
    RandomActions,
    base_policy,
    evaluate,
    make_policy,
    play_episode,
    run_episode,
)
from saint_torchrl.reproduction.experiments import Experiment, paper_experiments
from saint_torchrl.reproduction.plan import SweepPlan, build_specs, points_of
from saint_torchrl.reproduction.sweeps import RunSpec, load_results, run_sweep

__all__ = [
    "EVALUATION_METHODS",
    "METRICS",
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
