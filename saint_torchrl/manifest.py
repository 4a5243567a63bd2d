"""What a reader needs to reproduce a training run or a sweep elsewhere, written once per run: the manifest.

A manifest is a JSON object: this package's version and git commit (and whether tracked
files differ from it), SUMO's version (the eclipse-sumo wheel, ``sumo --version``, the
libsumo and traci wheels), torch, TorchRL, tensordict and the other libraries, Python and
the platform, plus what the run records of itself: every seed, its whole config (the
readings and calibrations, the traffic, the agents' settings) and, for a sweep, the
checkpoints it evaluated. :class:`~saint_torchrl.method.runs.TrainingRun` writes one into
``manifest.json`` of a run folder (and into ``summary.json``, the checkpoint, ``policy.pt``
and the loggers' config); :func:`~saint_torchrl.reproduction.sweeps.run_sweep` writes one
beside its results (``results.manifest.json``, which ``run_info.json`` embeds), and every
result row records the SUMO release that simulated it (:data:`ROW_KEY`).

Versions are read without importing anything heavy (``importlib.metadata``) and once per
process: ``sumo --version`` and git are asked once, then cached. Nothing here imports torch.

Examples:
    >>> manifest = run_manifest("training", {"seed": 3, "driver": "paper-regime"}, seeds={"worker_env_seeds": [3]})
    >>> manifest["seeds"], manifest["config"]["driver"]
    ({'seed': 3, 'worker_env_seeds': [3]}, 'paper-regime')
    >>> manifest["package"]["name"], manifest["sumo"]["version"] == sumo_version()
    ('saint-torchrl', True)
    >>> {"torch", "torchrl", "tensordict"} <= set(manifest["libraries"])
    True
"""

from __future__ import annotations

import collections
import copy
import datetime
import functools
import importlib.metadata
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from saint_torchrl.environment.sumo.common import find_sumo_binary

__all__ = [
    "MANIFEST_VERSION",
    "ROW_KEY",
    "UNKNOWN",
    "binary_release",
    "check_sumo_versions",
    "distribution_version",
    "environment",
    "git_state",
    "read_manifest",
    "recorded_sumo_version",
    "run_manifest",
    "seeds_of",
    "version_line",
    "sumo_version",
    "write_manifest",
]

logger = logging.getLogger(__name__)

MANIFEST_VERSION = 1  # bump when a key changes meaning
UNKNOWN = "unknown"  # a version that could not be read (or a row written before rows recorded one)
ROW_KEY = "sumo_version"  # the key a sweep's result row records the SUMO release under
# the libraries whose versions can change a run's numbers (ray and wandb: where runs execute and log)
LIBRARIES = ("torch", "torchrl", "tensordict", "numpy", "gymnasium", "ray", "wandb")
# what tells one machine's setup from another's (a resumed run keeps the earlier ones under "earlier")
ENVIRONMENT_KEYS = ("package", "git", "sumo", "libraries", "python", "platform")
GIT_TIMEOUT_S = 10
CHANGED_SHOWN = 50  # changed files listed in the manifest (the count is always there)
_PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the checkout holding saint_torchrl/, if it is one
_noted: set[str] = set()  # results files whose unversioned rows were noted (once per process)


def distribution_version(name: str) -> str | None:
    """An installed distribution's version from its metadata (no import), or ``None`` if it is not installed."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.cache
def sumo_version() -> str:
    """The SUMO release of this environment: the eclipse-sumo wheel's (else libsumo's), or :data:`UNKNOWN`.

    The eclipse-sumo wheel holds the ``sumo`` and ``netconvert`` binaries and the native
    backend's libsumocpp; pyproject pins libsumo and traci to the same release
    (``python -m saint_torchrl doctor`` checks they agree). Read from the wheels'
    metadata, once per process: what every result row records.
    """
    return distribution_version("eclipse-sumo") or distribution_version("libsumo") or UNKNOWN


@functools.cache
def version_line(binary: str) -> str:
    """The first line a SUMO binary prints for ``--version`` (asked once per process), or why there is none.

    :func:`binary_release` reads the release from it; the doctor shows it as it is.
    """
    try:
        out = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.SubprocessError) as error:
        return f"does not run ({error})"
    return next(iter(out.stdout.splitlines()), "").strip() or f"prints no version (exit {out.returncode})"


def _sumo_binary_version() -> dict[str, str | None]:
    """The ``sumo`` binary the package runs and the first line of its ``--version``."""
    try:
        binary = find_sumo_binary("sumo")
    except ValueError as error:
        return {"sumo_binary": None, "sumo --version": f"{UNKNOWN}: {error}"}
    return {"sumo_binary": binary, "sumo --version": version_line(binary)}


def binary_release(version_line: str | None) -> str | None:
    """The ``1.28.0`` in a SUMO binary's ``--version`` line (``None`` if there is none).

    Examples:
        >>> binary_release("Eclipse SUMO sumo 1.28.0"), binary_release("Eclipse SUMO netconvert Version v1_20_0+0123")
        ('1.28.0', '1.20.0')
    """
    match = re.search(r"(\d+)[._](\d+)[._](\d+)", version_line or "")
    return ".".join(match.groups()) if match else None


def _git(*args: str) -> subprocess.CompletedProcess:
    # --no-optional-locks: reading the state never takes index.lock (someone may be committing)
    return subprocess.run(
        ["git", "--no-optional-locks", "-C", str(_PACKAGE_ROOT), *args],
        capture_output=True,
        text=True,
        timeout=GIT_TIMEOUT_S,
        check=False,
    )


@functools.cache
def git_state() -> dict[str, Any]:
    """The checkout's commit and whether tracked files differ from it (asked once per process).

    ``dirty`` counts tracked files only (as ``git describe --dirty``); an installed
    package (no checkout) or a machine without git says so in ``note`` with ``commit``
    and ``dirty`` ``None``: the package version is then the reference.
    """
    if shutil.which("git") is None:
        return {"commit": None, "dirty": None, "note": "git not found: the package version is the reference"}
    if not (_PACKAGE_ROOT / ".git").exists():
        return {"commit": None, "dirty": None, "note": "not a git checkout (an installed package)"}
    try:
        head = _git("rev-parse", "HEAD")
        status = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError) as error:
        return {"commit": None, "dirty": None, "note": f"git failed: {error}"}
    if head.returncode != 0 or status.returncode != 0:
        return {"commit": None, "dirty": None, "note": f"git failed: {(head.stderr or status.stderr).strip()}"}
    changed = [line[3:] for line in status.stdout.splitlines() if line.strip()]
    state: dict[str, Any] = {"commit": head.stdout.strip(), "dirty": bool(changed), "changed_files": len(changed)}
    if changed:
        state["changed"] = changed[:CHANGED_SHOWN]
    return state


@functools.cache
def _environment() -> dict[str, Any]:
    return {
        "package": {"name": "saint-torchrl", "version": distribution_version("saint-torchrl") or UNKNOWN},
        "git": git_state(),
        "sumo": {
            "version": sumo_version(),
            "eclipse-sumo": distribution_version("eclipse-sumo"),
            "libsumo": distribution_version("libsumo"),
            "traci": distribution_version("traci"),
            **_sumo_binary_version(),
        },
        "libraries": {name: distribution_version(name) for name in LIBRARIES},  # None: not installed
        "python": platform.python_version(),
        "platform": {"system": platform.platform(), "machine": platform.machine(), "cpus": os.cpu_count()},
    }


def environment() -> dict[str, Any]:
    """This machine's part of a manifest (:data:`ENVIRONMENT_KEYS`), read once per process; a copy."""
    return copy.deepcopy(_environment())


def seeds_of(config: Mapping[str, Any]) -> dict[str, Any]:
    """The config's seed fields (``seed``, ``first_seed``, ``checkpoint_seeds``, ...).

    Examples:
        >>> seeds_of({"seed": 0, "first_seed": 10000, "runs": 5})
        {'seed': 0, 'first_seed': 10000}
    """
    return {key: value for key, value in config.items() if "seed" in key}


def run_manifest(
    kind: str, config: Mapping[str, Any], *, seeds: Mapping[str, Any] | None = None, **extra: Any
) -> dict[str, Any]:
    """A run's manifest: this machine (:func:`environment`), the command, every seed and the whole config.

    Args:
        kind: ``"training"`` or ``"sweep"``.
        config: the run's config as its files store it (JSON types).
        seeds: seeds the run derives beyond its config's seed fields (:func:`seeds_of`).
        extra: more keys (a sweep's ``checkpoints``).
    """
    return {
        "manifest_version": MANIFEST_VERSION,
        "kind": kind,
        "written": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": [Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "", *sys.argv[1:]],
        **environment(),
        "seeds": {**seeds_of(config), **(seeds or {})},
        "config": json.loads(json.dumps(dict(config), default=str)),  # tuples as lists, as the file will hold them
        **extra,
    }


def read_manifest(path: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest in ``path``, or ``None`` if there is none (or it does not parse)."""
    try:
        manifest = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def write_manifest(path: str | os.PathLike, manifest: Mapping[str, Any]) -> dict[str, Any]:
    """Writes ``manifest`` to ``path`` (atomically) and returns what was written.

    A run resumed on another setup (package, commit, SUMO, libraries, Python, platform)
    keeps what the file recorded before under ``"earlier"`` (oldest first), so a folder
    trained or swept on two machines says so; the same setup writes over it.
    """
    path = Path(path)
    written = dict(manifest)
    previous = read_manifest(path)
    if previous is not None:
        earlier = list(previous.get("earlier", []))
        before = {key: previous.get(key) for key in ("written", *ENVIRONMENT_KEYS)}
        if any(before[key] != written.get(key) for key in ENVIRONMENT_KEYS):
            earlier.append(before)
        if earlier:
            written["earlier"] = earlier
        for key in ("rows_without_version",):  # what the first manifest of a results file accepted
            if key in previous:
                written[key] = previous[key]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(written, indent=1, default=str))
    os.replace(tmp, path)
    return written


def recorded_sumo_version(manifest: Mapping[str, Any] | None) -> str | None:
    """The SUMO release a manifest records (``None``: no manifest, or one without a version)."""
    if not manifest:
        return None
    sumo = manifest.get("sumo")
    version = sumo.get("version") if isinstance(sumo, Mapping) else None
    return version if isinstance(version, str) else None


def check_sumo_versions(
    rows: Iterable[Mapping[str, Any]],
    *,
    source: str | os.PathLike,
    manifest: Mapping[str, Any] | None,
    current: str | None = None,
) -> dict[str, int]:
    """Flags a results file from another SUMO release than this one, when a sweep resumes into it.

    Logs a WARNING naming the versions the file holds (its rows' :data:`ROW_KEY`, and the
    release its ``manifest`` records) beside ``current``; the sweep goes on (its new rows
    record their own release). Rows without a version (written before rows recorded one)
    count as another version (:data:`UNKNOWN`) only where the file's manifest records a
    version and the rows came after it (more than the manifest's ``rows_without_version``);
    otherwise they are noted once per process at INFO.

    Args:
        rows: the result rows already in the file.
        source: the results file (named in the messages).
        manifest: the manifest the file's last sweep wrote (:func:`read_manifest`), or ``None``.
        current: this process's release (default :func:`sumo_version`).

    Returns:
        version -> rows of the file, ``unknown`` for rows without one.

    Examples:
        >>> import logging
        >>> check_sumo_versions([{"sumo_version": "1.20.0"}, {}], source="r.jsonl", manifest=None, current="1.28.0")
        {'1.20.0': 1, 'unknown': 1}
    """
    current = current or sumo_version()
    counts = dict(collections.Counter(row.get(ROW_KEY, UNKNOWN) for row in rows))
    recorded = recorded_sumo_version(manifest)
    others = {version: n for version, n in counts.items() if version not in (current, UNKNOWN)}
    unknown = counts.get(UNKNOWN, 0)
    if recorded is not None:
        accepted = int((manifest or {}).get("rows_without_version", 0))
        if unknown > accepted:
            others[UNKNOWN] = unknown - accepted
        if recorded != current and recorded not in others:
            others[recorded] = 0
    if others:
        held = ", ".join(
            f"SUMO {version} ({n} rows)" if n else f"SUMO {version} (its manifest)" for version, n in others.items()
        )
        logger.warning(
            "%s was written by another SUMO version than this sweep's: it holds %s; this sweep runs SUMO %s. "
            "The results will mix versions (a new --out-dir keeps them apart)",
            source,
            held,
            current,
        )
    elif unknown and recorded is None and str(source) not in _noted:
        _noted.add(str(source))
        logger.info(
            "%s: %d rows record no SUMO version (written before rows recorded one); this sweep runs SUMO %s",
            source,
            unknown,
            current,
        )
    return counts
