"""What a reproduction sweep runs: its configuration, and the runs that come out of it.

:class:`SweepPlan` (written torch-free in :mod:`saint_torchrl.reproduction.sweep_plan`) is
the configuration of ``recipes/evaluate.py`` (and its command line); :func:`build_specs`
turns it into the :class:`~saint_torchrl.reproduction.sweeps.RunSpec` s of every selected
experiment, checking everything before any simulation; :func:`points_of` groups finished
results by grid point. ``recipes/report.py`` rebuilds a finished sweep's plan from its
``run_info.json`` with :meth:`SweepPlan.from_dict`.

Agents of one's own (:class:`OwnAgent`) come from the plan's ``agent`` (``NAME=PATH``: a
trained run of this package, any method, DQN or PPO) and from ``build_specs``'
``policies`` (name -> a Python policy, or a path). Each is a method of its own, labelled
by its name, on the same traffic seeds as the harness's methods. A path with ``{seed}`` in it
(``ppo=runs/ppo-onramp-s{seed}/policy.pt``) names one agent per training seed of the plan
(``checkpoint_seeds``): run ``i`` evaluates the agent of seed ``i mod n``, as the harness's
methods do, so several trained seeds are one method. It joins the
experiments that evaluate ``saint`` (:func:`~saint_torchrl.reproduction.experiments.joins`):
under "all" those on its training scenario (read from its saved config; a Python policy
has none: every one), and every experiment named in the plan. Under "all", experiments
that no agent joins are left out: the sweep is the agents' comparison.

A trained run's runs are identified by its name and its file's content
(``RunSpec.run_id``), so a retrained file is run again. A Python policy runs in this
process (the sweep then has one worker; ``build_specs`` registers it,
:func:`~saint_torchrl.reproduction.evaluation.register_python_policy`), identified by its
name and its pickled content: the same policy again finds its runs done, a changed one
runs anew, and one that does not pickle (a lambda, a local function) runs anew every time.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import pickle
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.method.policy_file import PolicyFile, run_file
from saint_torchrl.reproduction.evaluation import register_python_policy
from saint_torchrl.reproduction.experiments import Experiment, joins, paper_experiments
from saint_torchrl.reproduction.sweep_plan import (  # torch-free, for evaluate.py's --help; re-exported here
    EVALUATION_METHODS,
    SweepPlan,
    check_agent_name,
    trained_label,
)
from saint_torchrl.reproduction.sweeps import SWEEP_BACKENDS, RunSpec

__all__ = [
    "OwnAgent",
    "SweepPlan",
    "build_specs",
    "find_checkpoint",
    "keep_methods",
    "own_agents",
    "points_of",
    "runs_here",
    "selected_experiments",
]

logger = logging.getLogger(__name__)

Points = dict[tuple[float, str], list[dict]]
# an agent of one's own as given: a Python policy (tensordict -> tensordict), or a trained run's file or folder
Agent = Callable | str | os.PathLike


@dataclasses.dataclass(frozen=True)
class OwnAgent:
    """An agent of one's own in a sweep: a trained run, or a Python policy.

    Build them with :func:`own_agents`.

    Args:
        name: its method name in the results and tables.
        checkpoint: the trained run (``policy.pt``, ``checkpoint.pt`` or a run folder), or
            one per training seed of the plan (a path given with ``{seed}``); None: a
            Python policy, registered under ``name`` in this process.
        scenario: the scenario it was trained on (None: a Python policy).
        label: what it is (``"SAINT-ACC (PPO)"``, ``"Python policy"``).
        digest: a Python policy's identity, its runs' ``checkpoint_sha``: its pickled
            content, or a fresh one where it does not pickle (a file's digest is taken by
            ``RunSpec``).

    Examples:
        >>> from saint_torchrl.reproduction.evaluation import ConstantActions
        >>> agent = own_agents(SweepPlan(), {"gap10": ConstantActions(gap=10.0)})["gap10"]
        >>> agent.label, agent.scenario, agent.python
        ('Python policy', None, True)
    """

    name: str
    checkpoint: str | tuple[str, ...] | None
    scenario: str | None
    label: str
    digest: str | None = None

    @property
    def python(self) -> bool:
        """A Python policy (it runs in this process)."""
        return self.checkpoint is None


def own_agents(plan: SweepPlan, policies: Mapping[str, Agent] | None = None) -> dict[str, OwnAgent]:
    """The plan's agents (``agent``: ``NAME=PATH``) and ``policies`` (name -> Python policy or path), checked.

    A trained run is loaded once here (a foreign or broken file fails now, naming it) to
    read what it is and the scenario it was trained on.
    """
    given: dict[str, Agent] = dict(plan.own_agents())
    for name, policy in (policies or {}).items():
        check_agent_name(name)
        if name in given:
            raise ValueError(f"agent {name!r} is given twice (in the plan's agent and in policies)")
        given[name] = policy
    agents = {}
    for name, agent in given.items():
        if isinstance(agent, str | os.PathLike):
            paths = seeded_paths(str(agent), plan.training_seeds())
            configs = []
            for path in paths:
                if not run_file(path).is_file():
                    raise FileNotFoundError(
                        f"agent {name!r}: no trained run at {path} (a policy.pt, a checkpoint.pt, or a run folder "
                        f"holding one: what recipes/saint_acc.py, zhu.py and saint_ppo.py write)"
                    )
                run = PolicyFile.read(path)
                run.build_agents()  # a config or weights that do not build fail here, naming the file
                configs.append(run.run_config())
            kinds = {(cfg["method"], cfg["algorithm"], str(cfg["scenario"])) for cfg in configs}
            if len(kinds) > 1:
                raise ValueError(f"agent {name!r}: its seeds' runs differ in method, algorithm or scenario: {kinds}")
            cfg = configs[0]
            label = trained_label(cfg["method"], cfg["algorithm"])
            checkpoint = paths[0] if len(paths) == 1 and paths[0] == str(agent) else paths
            agents[name] = OwnAgent(name, checkpoint, str(cfg["scenario"]), label)
            logger.info(
                "agent %s: %s trained on the %s (%d frames), %s",
                name,
                label,
                cfg["scenario"],
                cfg["trained_frames"],
                agent,
            )
        else:
            register_python_policy(name, agent)  # checks it is callable
            digest = _pickled_digest(agent)
            if digest is None:
                logger.warning("agent %s does not pickle: its runs cannot be recognised again, so they all run", name)
                digest = f"unpickled-{uuid.uuid4().hex[:8]}"  # never an earlier policy's runs
            agents[name] = OwnAgent(name, None, None, "Python policy", digest)
    return agents


def seeded_paths(path: str, seeds: Sequence[int]) -> tuple[str, ...]:
    """``path`` once per training seed where it holds ``{seed}``; else ``path`` alone.

    Examples:
        >>> seeded_paths("runs/ppo-onramp-s{seed}/policy.pt", (0, 1))
        ('runs/ppo-onramp-s0/policy.pt', 'runs/ppo-onramp-s1/policy.pt')
        >>> seeded_paths("runs/mine/policy.pt", (0, 1))
        ('runs/mine/policy.pt',)
    """
    if "{seed}" not in path:
        return (path,)
    try:
        return tuple(path.format(seed=seed) for seed in seeds)
    except (KeyError, IndexError, ValueError):
        raise ValueError(f"agent path {path!r}: {{seed}} is the only placeholder it may hold") from None


def _pickled_digest(policy: Callable) -> str | None:
    """sha256 (16 hex digits) of a Python policy's pickle (its content, as a file's digest); None if it won't pickle."""
    try:
        data = pickle.dumps(policy)
    except Exception:  # lambdas, local functions, open handles: pickle raises several kinds of error
        return None
    return hashlib.sha256(data).hexdigest()[:16]


def runs_here(specs: Sequence[RunSpec]) -> bool:
    """Whether some run evaluates a Python policy, which exists in this process only (the sweep runs here)."""
    return any(spec.checkpoint is None and spec.method not in EVALUATION_METHODS for spec in specs)


def find_checkpoint(plan: SweepPlan, agent: str, scenario: str, seed: int | None = None) -> Path:
    """The policy file of ``agent`` (a training method: ``"saint"``, ``"zhu"``, ...) for ``scenario`` in the folder.

    A missing one is a ``FileNotFoundError`` naming the folder, how to train the agent into
    it, and the folders beside it that hold the same agent.

    Args:
        seed: the training seed (default: the plan's first).
    """
    seed = plan.training_seeds()[0] if seed is None else seed
    stem = f"{agent}-{scenario}-s{seed}"
    folder = Path(plan.checkpoint_dir)
    candidates = [folder / f"{stem}-policy.pt", folder / stem / "policy.pt"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    where = f"--scenario {scenario} --seed {seed} --out-dir {folder / stem}"
    if agent == "ppo":
        train = f"`python recipes/saint_ppo.py {where}`"
    else:
        train = f"`python recipes/saint_acc.py --method {agent} {where}` (every seed and method: "
        train += f"`python recipes/train_seeds.py --scenarios {scenario} --policy-dir {folder}`)"
    beside = _folders_holding(folder, f"{stem}-policy.pt")
    elsewhere = f"; or evaluate other agents: --checkpoint-dir {' or '.join(beside)}" if beside else ""
    raise FileNotFoundError(
        f"no {agent} checkpoint for the {scenario} in {folder} (looked for "
        f"{', '.join(str(c) for c in candidates)}); train one with {train}{elsewhere}; or leave out the "
        f"experiments on the {scenario}"
        + (" (or sweep without it: --no-trained-ablation)" if agent == "ablation_trained" else "")
    )


def _folders_holding(folder: Path, name: str) -> list[str]:
    """The folders beside ``folder``, and its parent, that hold ``name`` (``docs/results/*/``, ``docs/results``)."""
    here, parent = folder.resolve(), folder.resolve().parent
    found = sorted({path.parent for path in (*parent.glob(f"*/{name}"), parent / name) if path.is_file()} - {here})
    return [os.path.relpath(path) for path in found]


def keep_methods(plan: SweepPlan, experiment: Experiment, agents: Sequence[str] = ()) -> Experiment | None:
    """``experiment`` with ``plan``'s ``methods`` and ``agents`` (your agents that join it); None: leave it out.

    An experiment named in ``experiments`` must have every requested method: one it lacks is
    a ``ValueError`` naming the methods it has (never a silent drop). Under "all", an
    experiment that has none of them (and that no agent joins) is left out, and one that
    has some runs those.

    Examples:
        >>> from saint_torchrl.reproduction.experiments import paper_experiments
        >>> algorithms = paper_experiments()["algorithms"]
        >>> keep_methods(SweepPlan(experiments=("algorithms",), methods=("ppo", "base")), algorithms)
        Traceback (most recent call last):
        ...
        ValueError: experiment 'algorithms' evaluates ('zhu', 'saint', 'ppo'), not ('base',): drop it from \
methods, or name experiments that evaluate it
        >>> keep_methods(SweepPlan(methods=("ppo", "base")), algorithms).methods  # not named: what it has
        ('ppo',)
        >>> keep_methods(SweepPlan(methods=("base",)), algorithms) is None
        True
    """
    unknown = set(plan.methods) - {"all", *EVALUATION_METHODS}
    if unknown or not plan.methods:
        raise ValueError(f"methods must be among {EVALUATION_METHODS} or 'all', got {sorted(unknown)}")
    if "all" in plan.methods:
        methods = experiment.methods
    else:
        missing = tuple(m for m in plan.methods if m not in experiment.methods)
        if missing and experiment.name in plan.experiments:
            them = "it" if len(missing) == 1 else "them"
            switched_off = "ablation_trained" in missing and not plan.trained_ablation
            raise ValueError(
                f"experiment {experiment.name!r} evaluates {experiment.methods}, not {missing}: drop {them} "
                f"from methods, or name experiments that evaluate {them}"
                + (" (ablation_trained: trained_ablation is off)" if switched_off else "")
            )
        methods = tuple(m for m in experiment.methods if m in plan.methods)
    if not methods and not agents:
        return None  # "all experiments" means those that evaluate one of these methods
    return dataclasses.replace(experiment, methods=(*methods, *agents), agents=tuple(agents))


def selected_experiments(plan: SweepPlan, agents: Mapping[str, OwnAgent] | None = None) -> dict[str, Experiment]:
    """The plan's experiments with its grids, settings, methods and agents (checks names, simulates nothing).

    Args:
        agents: the agents of one's own (default: the plan's, :func:`own_agents`).

    Raises:
        ValueError: a requested method or agent that a named experiment lacks, or that no
            selected experiment evaluates (naming the experiments that do).
    """
    agents = own_agents(plan) if agents is None else agents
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
    selected = {}
    for name in plan.selected():
        experiment, named = experiments[name], name in plan.experiments
        joining = [a for a, agent in agents.items() if joins(experiment, agent.scenario, named=named)]
        if named and agents and not joining:
            raise ValueError(
                f"experiment {name!r} evaluates {experiment.methods}: agents of one's own ({', '.join(agents)}) join "
                f"experiments that evaluate saint; drop it from experiments"
            )
        if agents and not joining:
            continue  # "all", with agents of one's own: the experiments they join
        for a in joining:
            if agents[a].scenario not in (None, experiment.scenario):
                logger.warning(
                    "agent %s, trained on the %s, is evaluated on the %s (%s)",
                    a,
                    agents[a].scenario,
                    experiment.scenario,
                    name,
                )
        kept = keep_methods(plan, experiment, joining)
        if kept is not None:
            selected[name] = kept
    for method in [m for m in plan.methods if m != "all"]:
        if not any(method in experiment.methods for experiment in selected.values()):
            having = [n for n, e in experiments.items() if method in e.methods]
            raise ValueError(
                f"none of the experiments {plan.selected()} evaluates method {method!r}"
                + (f"; these do: {having}, name them in experiments" if having else "")
                + ("; the penetration sweeps do unless --no-trained-ablation" if method == "ablation_trained" else "")
            )
    for name, agent in agents.items():
        if not any(name in experiment.agents for experiment in selected.values()):
            having = [n for n, e in experiments.items() if joins(e, agent.scenario)]
            raise ValueError(
                f"agent {name!r} ({agent.label} trained on the {agent.scenario}) joins none of the experiments "
                f"{plan.selected()}; it joins those that evaluate saint on its scenario, {having}: name them"
            )
    return selected


def build_specs(
    plan: SweepPlan, policies: Mapping[str, Agent] | None = None
) -> dict[str, tuple[Experiment, list[RunSpec]]]:
    """experiment name -> (Experiment, its RunSpecs); raises on any bad setting, simulating nothing.

    Args:
        plan: the sweep.
        policies: agents of one's own beside the plan's ``agent``: name -> a Python policy
            (called on each decision's tensordict, writing ``("acc", "action")`` and
            ``("ttc", "action")``, as :func:`~saint_torchrl.reproduction.evaluation.make_policy`'s
            do) or a trained run's path. A Python policy runs in this process.
    """
    agents = own_agents(plan, policies)
    experiments = selected_experiments(plan, agents)
    if plan.workers < 0:
        raise ValueError(f"workers must be >= 0 (0: all cores), got {plan.workers}")
    if plan.backend not in SWEEP_BACKENDS:
        raise ValueError(f"backend must be one of {SWEEP_BACKENDS}, got {plan.backend!r}")
    python = [name for name, agent in agents.items() if agent.python]
    if python and plan.backend != "process":
        raise ValueError(f"Python policies ({', '.join(python)}) run in this process: backend must be 'process'")
    built = {}
    for name, experiment in experiments.items():
        experiment.validate(plan.runs)
        checkpoints: dict[str, str | Sequence[str] | None] = {
            agent: [str(find_checkpoint(plan, agent, scenario, seed)) for seed in plan.training_seeds()]
            for agent, scenario in experiment.checkpoints_needed()
        }
        checkpoints.update({a: agents[a].checkpoint for a in experiment.agents})  # a Python policy: None
        specs = experiment.run_specs(plan.runs, checkpoints, first_seed=plan.first_seed)
        # a Python policy has no file to digest: its identity is its pickled content
        specs = [
            dataclasses.replace(spec, checkpoint_sha=agents[spec.method].digest) if spec.method in python else spec
            for spec in specs
        ]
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
