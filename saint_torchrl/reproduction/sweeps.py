"""Runs many evaluation episodes in parallel, streaming each result to a file as it ends.

A :class:`RunSpec` is one greedy episode: a method, its checkpoint, the env settings
and a traffic seed. Its ``run_id`` hashes what determines the episode (the checkpoint's
bytes included, so a retrained agent is a different run), so a run shared by several
experiments (Base at the same traffic, whatever the nominal penetration rate) is
simulated once. :func:`run_sweep` skips every run already in the results file: an
interrupted sweep, rerun with the same command, loses only the runs that were in flight.

The results file is JSON lines, one finished run a line, appended and flushed as each
run ends (a partial last line from a killed writer is ignored on reading). A run that
fails is retried once from its seed; if it fails again it is listed in
``results.failed.jsonl`` (never as a row) and the sweep goes on. The file, its lock and
that list are :mod:`saint_torchrl.reproduction.results_file`'s.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import hashlib
import itertools
import json
import logging
import multiprocessing
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from saint_torchrl.environment.conditions import (
    DECISION_INTERVAL,
    EPISODE_LENGTH,
    STEP_LENGTH,
    TRAFFIC_SETTINGS,
    unused_settings,
)
from saint_torchrl.environment.demand import TrafficDemand
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.vehicles import DEFAULT_ACC, DEFAULT_DRIVER, LEGACY_ACC, AccVehicle, HumanDriver
from saint_torchrl.manifest import (
    ROW_KEY,
    UNKNOWN,
    check_sumo_versions,
    run_manifest,
    sumo_version,
    write_manifest,
)
from saint_torchrl.method.policy_file import run_file
from saint_torchrl.method.runs import SETTINGS_BEFORE_THEY_EXISTED, ProgressFactory
from saint_torchrl.reproduction.evaluation import constant_threshold, make_policy, policy_env, run_episode
from saint_torchrl.reproduction.ray_backend import run_on_ray  # imports Ray only when a sweep runs on it
from saint_torchrl.reproduction.results_file import (
    HARNESS_VERSION,
    FailedRuns,
    ends_with_newline,
    exclusive_results,
    failures_path,
    load_results,
    manifest_path,
    previous_manifest,
)

__all__ = [
    "NOT_USED",
    "SWEEP_BACKENDS",
    "RunSpec",
    "available_cores",
    "checkpoint_digest",
    "run_sweep",
    "validate_specs",
]

logger = logging.getLogger(__name__)

SWEEP_BACKENDS = ("process", "ray")  # where a sweep's runs execute: a local process pool, or Ray tasks
# What a run records for a setting its scenario does not use (environment.conditions.unused_settings):
# the same run whatever the value given. 0.0 is also what runs recorded for a flow that did
# not exist yet (the roundabout's entry flow), so their ids stay.
NOT_USED = 0.0
# A field added after runs were recorded (method.runs.SETTINGS_BEFORE_THEY_EXISTED) at the
# value every earlier run had keeps the run id it had before the field existed, so the
# recorded rows still count; any other value gets a new id.
_NEVER = object()


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One evaluation episode. Build it with :meth:`make`, which normalises the settings.

    ``experiment``, ``x`` and ``run`` label the run; every other field determines it. The
    traffic condition's fields are :data:`~saint_torchrl.environment.conditions.TRAFFIC_SETTINGS`;
    those the scenario does not use (:func:`~saint_torchrl.environment.conditions.unused_settings`)
    hold :data:`NOT_USED`.

    Examples:
        >>> spec = RunSpec.make(experiment="pr", method="base", scenario="onramp", x=0.4, run=0, seed=10000,
        ...                     penetration_rate=0.4)
        >>> spec.penetration_rate  # Base has no equipped vehicles whatever the nominal rate
        0.0
        >>> spec.exit_inflow  # an on-ramp has no off-ramp
        0.0
    """

    method: str
    scenario: str
    seed: int
    penetration_rate: float
    merge_inflow: float
    exit_inflow: float
    mainline_inflow: float
    decision_interval: float
    episode_length: float
    checkpoint: str | None = None
    checkpoint_sha: str | None = None
    ttc_threshold: float | None = None
    keep_latencies: bool = False
    driver: str = DEFAULT_DRIVER
    entry_inflow: float = 0.0
    acc_vehicle: str = DEFAULT_ACC
    step_length: float = STEP_LENGTH
    experiment: str = ""
    x: float = 0.0
    run: int = 0

    @classmethod
    def make(
        cls,
        *,
        experiment: str,
        method: str,
        scenario: str,
        x: float,
        run: int,
        seed: int,
        checkpoint: str | None = None,
        penetration_rate: float = TrafficDemand.penetration_rate,
        merge_inflow: float = TrafficDemand.merge_inflow,
        exit_inflow: float = TrafficDemand.exit_inflow,
        mainline_inflow: float = TrafficDemand.mainline_inflow,
        entry_inflow: float = TrafficDemand.entry_inflow,
        decision_interval: float = DECISION_INTERVAL,
        episode_length: float = EPISODE_LENGTH,
        ttc_threshold: float | None = None,
        keep_latencies: bool = False,
        driver: str = DEFAULT_DRIVER,
        acc_vehicle: str = DEFAULT_ACC,
        step_length: float = STEP_LENGTH,
    ) -> RunSpec:
        HumanDriver.preset(driver)  # an unknown preset fails here, before any run
        AccVehicle.preset(acc_vehicle)
        if method == "base":  # no intelligent ACC: the same traffic at every nominal rate and interval
            penetration_rate, decision_interval = 0.0, DECISION_INTERVAL
            acc_vehicle = LEGACY_ACC  # no equipped vehicle drives it: Base's recorded runs keep their ids
        ttc_threshold = constant_threshold(method, ttc_threshold)
        numbers = dict(
            penetration_rate=penetration_rate,
            merge_inflow=merge_inflow,
            exit_inflow=exit_inflow,
            mainline_inflow=mainline_inflow,
            entry_inflow=entry_inflow,
            decision_interval=decision_interval,
            episode_length=episode_length,
        )
        unused = unused_settings(scenario)  # settings that do not exist in this scenario are NOT_USED
        numbers = {name: NOT_USED if name in unused else float(value) for name, value in numbers.items()}
        sha = checkpoint_digest(checkpoint) if checkpoint is not None else None
        return cls(
            method=method,
            scenario=scenario,
            seed=int(seed),
            **numbers,
            checkpoint=str(checkpoint) if checkpoint is not None else None,
            checkpoint_sha=sha,
            ttc_threshold=None if ttc_threshold is None else float(ttc_threshold),
            keep_latencies=keep_latencies,
            driver=driver,
            acc_vehicle=acc_vehicle,
            step_length=float(step_length),
            experiment=experiment,
            x=float(x),
            run=int(run),
        )

    @property
    def run_id(self) -> str:
        identity = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in ("experiment", "x", "run", "checkpoint")
            and SETTINGS_BEFORE_THEY_EXISTED.get(f.name, _NEVER) != getattr(self, f.name)
        }
        return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]

    def env_kwargs(self) -> dict:
        """The env's arguments: the seed and the traffic condition, less the settings the scenario does not use."""
        unused = unused_settings(self.scenario)  # NOT_USED here: the env keeps its default, which has no effect
        return {**{name: getattr(self, name) for name in TRAFFIC_SETTINGS if name not in unused}, "seed": self.seed}

    def record(self) -> dict:
        """What determines the run (a shared run belongs to several points: no point labels)."""
        fields = {k: v for k, v in dataclasses.asdict(self).items() if k not in ("experiment", "x", "run")}
        return {"run_id": self.run_id, "harness_version": HARNESS_VERSION, **fields}


def checkpoint_digest(path: str | os.PathLike) -> str:
    """sha256 (first 16 hex digits) of a checkpoint file (a run folder: its policy file)."""
    path = run_file(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    stat = path.stat()
    return _digest(str(path.resolve()), stat.st_mtime_ns, stat.st_size)  # a retrained file is hashed again


@functools.cache
def _digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def validate_specs(specs: Sequence[RunSpec]) -> None:
    """Builds every distinct env and policy once, without simulating: bad settings fail here."""
    for kwargs in {tuple(sorted({k: v for k, v in s.env_kwargs().items() if k != "seed"}.items())) for s in specs}:
        SumoHighwayEnv(**dict(kwargs)).close()  # validates every argument; starts no SUMO
    for method, checkpoint, threshold in {(s.method, s.checkpoint, s.ttc_threshold) for s in specs}:
        make_policy(method, checkpoint, ttc_threshold=threshold)


_POLICY_CACHE: dict = {}


def available_cores() -> int:
    """Cores this process may run on (a container's share, not the host's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _init_worker(torch_threads: int) -> None:
    torch.set_num_threads(torch_threads)


def execute(spec: RunSpec) -> dict:
    """Runs one episode (in whatever process calls it) and returns its result row."""
    if spec.method == "random":
        policy = make_policy("random", seed=spec.seed)
    else:
        key = (spec.method, spec.checkpoint, spec.checkpoint_sha, spec.ttc_threshold)
        if key not in _POLICY_CACHE:
            _POLICY_CACHE[key] = make_policy(spec.method, spec.checkpoint, ttc_threshold=spec.ttc_threshold)
        policy = _POLICY_CACHE[key]
    env = policy_env(policy, **spec.env_kwargs())  # a per-vehicle policy plays on the multi-agent env
    try:
        start = time.perf_counter()
        metrics = run_episode(env, policy, keep_latencies=spec.keep_latencies)
        wall = time.perf_counter() - start
    finally:
        env.close()
    # the SUMO release that simulated it (a resumed sweep on another release is flagged: manifest)
    return {**spec.record(), **metrics, "wall_s": wall, "pid": os.getpid(), ROW_KEY: sumo_version()}


def run_sweep(
    specs: Iterable[RunSpec],
    results_path: str | Path,
    *,
    workers: int | None = None,
    progress: ProgressFactory | None = None,
    torch_threads: int = 1,
    backend: str = "process",
    ray_address: str | None = None,
    manifest: Mapping[str, Any] | None = None,
) -> dict[str, dict]:
    """Runs every spec not yet in ``results_path``; returns run_id -> row for all specs.

    Args:
        specs: the runs (duplicates by ``run_id`` run once).
        results_path: the JSON-lines results file, appended to as runs finish.
        workers: processes, each with its own SUMO (default: all cores; on Ray with an
            ``ray_address``, the cluster's CPUs); 1 runs in this process (``process``).
        progress: makes a progress bar over the runs to do (e.g. ``tqdm``); none by default.
        torch_threads: torch threads per worker (the policies are tiny MLPs).
        backend: ``"process"`` (a local pool) or ``"ray"`` (Ray tasks, see
            :mod:`~saint_torchrl.reproduction.ray_backend`): the same rows either way.
        ray_address: the Ray cluster to use (default: start a local one).
        manifest: more of the sweep's manifest (``reproduction.pipeline`` gives the plan's
            ``config`` and its agents' training); written with this machine's versions, the
            runs' traffic seeds and checkpoints to :func:`manifest_path` before the runs.
    """
    if backend not in SWEEP_BACKENDS:
        raise ValueError(f"backend must be one of {SWEEP_BACKENDS}, got {backend!r}")
    specs = list({spec.run_id: spec for spec in specs}.values())
    if workers is None and not (backend == "ray" and ray_address):
        workers = available_cores()
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    results_path = Path(results_path)
    results_path.parent.mkdir(parents=True, exist_ok=True)
    with exclusive_results(results_path):  # a second sweep on this file fails here, before any run
        done = load_results(results_path)
        versions = check_sumo_versions(done.values(), source=results_path, manifest=previous_manifest(results_path))
        # run 0 of every point first: an interrupted sweep leaves every point with some runs
        todo = sorted((spec for spec in specs if spec.run_id not in done), key=lambda spec: spec.run)
        if len(todo) < len(specs):
            logger.info("%d of %d runs already in %s: skipped", len(specs) - len(todo), len(specs), results_path)
        if todo:
            validate_specs(todo)
            sweep = run_manifest(
                "sweep",
                (manifest or {}).get("config", {}),
                seeds={"traffic_seeds": sorted({spec.seed for spec in specs})},
                results=results_path.name,
                runs=len(specs),
                checkpoints={spec.checkpoint: spec.checkpoint_sha for spec in specs if spec.checkpoint},
                rows_without_version=versions.get(UNKNOWN, 0),  # kept from the file's first manifest
                **{key: value for key, value in (manifest or {}).items() if key != "config"},
            )
            write_manifest(manifest_path(results_path), sweep)
        bar = progress(total=len(todo), desc="runs", unit="run", smoothing=0.05) if progress is not None else None
        failures = FailedRuns(failures_path(results_path))
        with results_path.open("a") as out:
            if results_path.stat().st_size and not ends_with_newline(results_path):
                out.write("\n")  # a killed writer's partial line must not swallow the next result

            def keep(row: dict) -> None:
                out.write(json.dumps(row) + "\n")
                out.flush()
                os.fsync(out.fileno())
                done[row["run_id"]] = row
                if bar is not None:
                    bar.update(1)

            if backend == "ray":
                run_on_ray(todo, execute, keep, workers, torch_threads, ray_address, failures)
            elif workers == 1 or len(todo) <= 1:
                threads = torch.get_num_threads()
                _init_worker(torch_threads)
                try:
                    for spec in todo:
                        _run_here(spec, keep, failures)
                finally:
                    torch.set_num_threads(threads)
            else:
                _run_in_pool(todo, keep, workers or available_cores(), torch_threads, failures)
        if bar is not None:
            bar.close()
        failures.report()
        return {spec.run_id: done[spec.run_id] for spec in specs if spec.run_id in done}


def _run_here(spec: RunSpec, keep, failures: FailedRuns) -> None:
    """Runs ``spec`` in this process; a failed run is retried once, then recorded (:meth:`FailedRuns.retry`)."""
    for attempt in itertools.count(1):
        try:
            keep(execute(spec))
            return
        except Exception as error:
            if not failures.retry(spec, attempt, error):
                return


def _run_in_pool(todo: list[RunSpec], keep, workers: int, torch_threads: int, failures: FailedRuns) -> None:
    """Runs ``todo`` in ``workers`` processes; a failed run is retried once, then recorded."""
    context = multiprocessing.get_context("spawn")  # libsumo holds one simulation per process
    with concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_init_worker, initargs=(torch_threads,)
    ) as pool:
        pending = {pool.submit(execute, spec): (spec, 1) for spec in todo}
        while pending:
            finished, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                spec, attempt = pending.pop(future)
                error = future.exception()
                if error is None:
                    keep(future.result())
                elif failures.retry(spec, attempt, error):
                    pending[pool.submit(execute, spec)] = (spec, attempt + 1)
