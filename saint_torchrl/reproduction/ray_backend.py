"""The sweep's runs as Ray tasks: the same results file and resume, past one machine.

:func:`run_on_ray` is what ``run_sweep(..., backend="ray")`` calls, with the function
that runs one episode (``sweeps.execute``): each task
calls it in a Ray worker process, one SUMO per process; at most ``workers`` tasks are in
flight, finished rows are written by the caller as they arrive, and a failed run is
retried once from its seed, then recorded as failed without stopping the sweep, exactly
as with the local process pool. This module knows nothing of the sweep's runs beyond
that function and the failure policy it is handed, so ``sweeps`` imports it and not
the reverse (``sweeps`` chooses the backend, in one place).

Ray is an optional extra (``pip install -e ".[ray]"``). Without ``address`` a local
cluster of ``workers`` CPUs is started (and stopped afterwards) unless one is already
running in this process; with ``address`` (``"auto"``, ``"ray://host:10001"``, ...) the
tasks go to that cluster, which must have this package and its scenarios installed on
every node.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import torch

__all__ = ["RetryPolicy", "run_on_ray"]


class RetryPolicy(Protocol):
    """What :func:`run_on_ray` needs of the sweep's failure policy (``results_file.FailedRuns`` is one)."""

    def retry(self, spec: Any, attempt: int, error: BaseException) -> bool: ...


def _import_ray():
    try:
        import ray
    except ImportError as error:
        raise ImportError("backend='ray' needs Ray: pip install -e \".[ray]\" (or pip install ray)") from error
    return ray


def _execute(execute: Callable[[Any], dict], spec: Any, torch_threads: int) -> dict:
    torch.set_num_threads(torch_threads)
    return execute(spec)


def run_on_ray(
    todo: Sequence[Any],
    execute: Callable[[Any], dict],
    keep: Callable[[dict], None],
    workers: int | None,
    torch_threads: int,
    address: str | None,
    failures: RetryPolicy,
) -> None:
    """Runs ``execute(spec)`` for each of ``todo`` as Ray tasks, ``keep``-ing each row as it arrives.

    ``execute`` must be importable by name (a module-level function): Ray sends it to the
    workers by reference. See the module doc for the rest.
    """
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        ray.init(
            address=address or None,
            num_cpus=None if address else workers,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    try:
        in_flight = workers or max(int(ray.cluster_resources().get("CPU", 1)), 1)
        task = ray.remote(num_cpus=1, max_retries=0)(_execute)
        queue = [(spec, 1) for spec in todo]
        pending: dict = {}
        while queue or pending:
            while queue and len(pending) < in_flight:
                spec, attempt = queue.pop(0)
                pending[task.remote(execute, spec, torch_threads)] = (spec, attempt)
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec, attempt = pending.pop(ready[0])
            try:
                keep(ray.get(ready[0]))
            except Exception as error:  # the task's own exception, re-raised by Ray
                if failures.retry(spec, attempt, error):  # once more from the same seed, first in the queue
                    queue.insert(0, (spec, attempt + 1))
    finally:
        if started:
            ray.shutdown()
