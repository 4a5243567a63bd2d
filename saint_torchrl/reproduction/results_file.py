"""A sweep's results file: JSON lines streamed as runs end, the lock, the failed runs and the manifest's place.

:func:`load_results` reads the rows back (a cut or edited line is left out with a warning, so
its run is redone); :func:`exclusive_results` keeps a second sweep off a file one is writing;
:class:`FailedRuns` lists the runs that failed twice beside the rows (``results.failed.jsonl``);
:func:`manifest_path` is where the sweep's manifest goes (:mod:`saint_torchrl.manifest`).
:mod:`saint_torchrl.reproduction.sweeps` runs the episodes that write them.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from saint_torchrl.manifest import read_manifest
from saint_torchrl.method.runs import retry_after

__all__ = [
    "HARNESS_VERSION",
    "FailedRuns",
    "exclusive_results",
    "failures_path",
    "load_results",
    "manifest_path",
    "previous_manifest",
]

logger = logging.getLogger(__name__)


class Run(Protocol):
    """What the failed-runs list records of a run (``sweeps.RunSpec`` is one; importing it would be a circle)."""

    @property
    def run_id(self) -> str: ...

    @property
    def method(self) -> str: ...

    @property
    def experiment(self) -> str: ...

    @property
    def x(self) -> float: ...

    @property
    def run(self) -> int: ...

    @property
    def seed(self) -> int: ...

    @property
    def scenario(self) -> str: ...


# Bump when what a run measures changes (a metric added or redefined): rows of another
# version are not "done", so the same command reruns them (later lines win on reading).
# (A new setting needs no bump: see SETTINGS_BEFORE_THEY_EXISTED.)
HARNESS_VERSION = 1


def load_results(path: str | Path, *, current_only: bool = True) -> dict[str, dict]:
    """run_id -> result row of a results file (empty if it does not exist).

    A line that is not a result row (cut by an interrupted write, edited, or not JSON at
    all) is left out with a warning naming the file and its line, so its run counts as
    not done and the sweep runs it again.

    Args:
        current_only: keep only rows of this :data:`HARNESS_VERSION` (rows without a
            version are version 1).
    """
    path = Path(path)
    rows: dict[str, dict] = {}
    if not path.is_file():
        return rows
    with path.open("rb") as handle:  # bytes: one undecodable line must not end the read
        for number, line in enumerate(handle, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except ValueError:  # JSONDecodeError, UnicodeDecodeError
                row = None
            if not isinstance(row, dict) or not isinstance(row.get("run_id"), str):
                logger.warning(
                    "%s:%d is not a result row (an interrupted write, or an edit?); ignored, its run is redone",
                    path,
                    number,
                )
                continue
            if not current_only or row.get("harness_version", 1) == HARNESS_VERSION:
                rows[row["run_id"]] = row
    return rows


def ends_with_newline(path: Path) -> bool:
    with path.open("rb") as handle:
        handle.seek(-1, os.SEEK_END)
        return handle.read(1) == b"\n"


def manifest_path(results_path: Path) -> Path:
    """Where a sweep records what reproduces its results (``results.manifest.json``: :mod:`saint_torchrl.manifest`)."""
    return results_path.with_name(results_path.stem + ".manifest.json")


def previous_manifest(results_path: Path) -> dict | None:
    """The manifest of the last sweep into ``results_path``, or the one its folder's ``run_info.json`` holds."""
    found = read_manifest(manifest_path(results_path))
    if found is None:
        info = read_manifest(results_path.with_name("run_info.json"))  # written by reproduction.pipeline
        found = info.get("manifest") if info is not None and isinstance(info.get("manifest"), dict) else None
    return found


def failures_path(results_path: Path) -> Path:
    """Where a sweep lists the runs that failed twice (``results.failed.jsonl``)."""
    return results_path.with_name(results_path.stem + ".failed" + results_path.suffix)


class FailedRuns:
    """The runs of this sweep that failed twice: never a row in the results, listed beside them.

    The list is rewritten by every sweep, so it names what the last sweep could not do;
    rerunning the same command tries those runs again. :meth:`retry` is the failure policy
    of every backend (:func:`~saint_torchrl.method.runs.retry_after`).
    """

    def __init__(self, path: Path):
        self.path = path
        self.runs: list[dict] = []
        path.unlink(missing_ok=True)

    def retry(self, spec: Run, attempt: int, error: BaseException) -> bool:
        """After ``spec``'s ``attempt``-th try failed: True to run it once more from its seed, else recorded."""
        if retry_after(attempt):
            logger.warning("run %s failed (%s): retrying it once", spec.run_id, error)
            return True
        self.record(spec, error)
        return False

    def record(self, spec: Run, error: BaseException) -> None:
        entry = {
            "run_id": spec.run_id,
            "method": spec.method,
            "experiment": spec.experiment,
            "x": spec.x,
            "run": spec.run,
            "seed": spec.seed,
            "scenario": spec.scenario,
            "error": f"{type(error).__name__}: {error}",
        }
        self.runs.append(entry)
        with self.path.open("a") as out:
            out.write(json.dumps(entry) + "\n")
        logger.error(
            "run %s (%s, %s x=%g, run %d, seed %d) failed twice and is recorded as failed: %s",
            spec.run_id,
            spec.method,
            spec.experiment,
            spec.x,
            spec.run,
            spec.seed,
            entry["error"],
        )

    def report(self) -> None:
        if self.runs:
            logger.error(
                "%d run(s) failed twice; listed in %s; rerun the same command to try them again",
                len(self.runs),
                self.path,
            )


@contextlib.contextmanager
def exclusive_results(results_path: Path) -> Iterator[None]:
    """Holds ``<results>.lock`` while a sweep reads and appends ``results_path``.

    Two sweeps on one results file would run the same specs twice and interleave their
    rows: the second one gets a clear error instead. The lock is the kernel's
    (``flock``), so a killed sweep leaves no stale lock behind.
    """
    lock_path = results_path.with_name(results_path.name + ".lock")
    with lock_path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RuntimeError(
                f"another sweep is writing {results_path} (it holds {lock_path}): wait for it to "
                f"finish or give this one another --out-dir"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
