"""What a reproduction sweep runs: its configuration, and the runs that come out of it.

:class:`SweepPlan` (written torch-free in :mod:`saint_torchrl.reproduction.settings`) is
the configuration of ``recipes/evaluate.py`` (and its command line); :func:`build_specs`
turns it into the :class:`~saint_torchrl.reproduction.sweeps.RunSpec` s of every selected
experiment, checking everything before any simulation; :func:`points_of` groups finished
results by grid point. ``recipes/report.py`` rebuilds a finished sweep's plan from its
``run_info.json`` with :meth:`SweepPlan.from_dict`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.reproduction.experiments import Experiment, paper_experiments
from saint_torchrl.reproduction.settings import SweepPlan  # torch-free, for evaluate.py's --help; re-exported here
from saint_torchrl.reproduction.sweeps import SWEEP_BACKENDS, RunSpec

__all__ = ["SweepPlan", "build_specs", "find_checkpoint", "points_of", "selected_experiments"]

Points = dict[tuple[float, str], list[dict]]


def find_checkpoint(plan: SweepPlan, agent: str, scenario: str, seed: int | None = None) -> Path:
    """The policy file of ``agent`` (a training method: ``"saint"``, ``"zhu"``, ...) for ``scenario`` in the plan's folder.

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
        + (" (or sweep without it: --no-trained-ablation)" if agent == "ablation_trained" else "")
    )


def selected_experiments(plan: SweepPlan) -> dict[str, Experiment]:
    """The plan's experiments with its grids, settings and methods (checks names, simulates nothing)."""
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
        acc_vehicle=plan.acc_vehicle,
        step_length=plan.step_length,
        trained_ablation=plan.trained_ablation,
    )
    selected = {name: plan.keep_methods(experiments[name]) for name in plan.selected()}
    return {name: experiment for name, experiment in selected.items() if experiment is not None}


def build_specs(plan: SweepPlan) -> dict[str, tuple[Experiment, list[RunSpec]]]:
    """experiment name -> (Experiment, its RunSpecs); raises on any bad setting, simulating nothing."""
    experiments = selected_experiments(plan)
    if plan.workers < 0:
        raise ValueError(f"workers must be >= 0 (0: all cores), got {plan.workers}")
    if plan.backend not in SWEEP_BACKENDS:
        raise ValueError(f"backend must be one of {SWEEP_BACKENDS}, got {plan.backend!r}")
    built = {}
    for name, experiment in experiments.items():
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
