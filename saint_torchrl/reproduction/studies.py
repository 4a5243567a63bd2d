"""What the no-learning studies share: their episodes in worker processes, their rows in a CSV.

``recipes/step_length.py``, ``recipes/time_gap.py`` and ``recipes/efficiency_readings.py`` each
run a grid of fixed-policy episodes and keep one row per episode. Nothing here imports torch,
so a recipe's ``--help`` stays instant.
"""

from __future__ import annotations

import csv
import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["run_in_processes", "write_rows"]


def run_in_processes(
    function: Callable[..., dict],
    arguments: Sequence[tuple],
    *,
    workers: int,
    progress: Callable[..., Iterable] | None = None,
) -> list[dict]:
    """``function(*args)`` for every tuple of ``arguments``, in ``workers`` spawned processes, in order.

    One SUMO per process (libsumo and the native backend hold one simulation each); spawned,
    not forked, so a worker starts without the parent's simulation. ``function`` must be
    importable (a module-level function). ``progress`` wraps the results as they come, called
    like ``tqdm(iterable, total=..., desc=...)``.

    Raises:
        ValueError: ``workers`` below 1, before any process starts.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    with mp.get_context("spawn").Pool(workers) as pool:
        results = pool.imap(_star, [(function, args) for args in arguments])
        if progress is not None:
            results = progress(results, total=len(arguments), desc="episodes")
        return list(results)


def _star(item: tuple[Callable[..., Any], tuple]) -> Any:
    function, args = item
    return function(*args)


def write_rows(path: str | Path, rows: Sequence[dict]) -> Path:
    """Writes ``rows`` (dicts with the same keys) as a CSV, creating the folder; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path
