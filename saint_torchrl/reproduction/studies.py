"""What the no-learning studies share: their settings' checks, their episodes in worker processes, their rows in a CSV.

``recipes/step_length.py``, ``recipes/time_gap.py`` and ``recipes/efficiency_readings.py`` each
run a grid of fixed-policy episodes and keep one row per episode. Nothing here imports torch,
so a recipe's ``--help`` stays instant.
"""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from saint_torchrl.environment.demand import MAX_LANE_FLOW, HumanDriver

__all__ = ["check_study", "run_in_processes", "write_rows"]

# a study's setting -> (least, most, whether the least is allowed, unit): every value of it, or of its grid, lies there
_RANGES = {
    "penetration_rate": (0.0, 1.0, True, ""),
    "merge_inflow": (0.0, MAX_LANE_FLOW, True, " veh/h"),
    "exit_inflow": (0.0, MAX_LANE_FLOW, True, " veh/h"),
    "entry_inflow": (0.0, MAX_LANE_FLOW, True, " veh/h"),
    "mainline_inflow": (0.0, MAX_LANE_FLOW, False, " veh/h/lane"),
    "time_gap": (0.0, math.inf, False, " s"),
    "step_length": (0.0, math.inf, False, " s"),
    "episode_length": (0.0, math.inf, False, " s"),
    # the ACC agent's grid, whole metres (environment.actions' MIN_GAP, GAP_STEP, MAX_GAP, not imported: it loads
    # torch; tests/reproduction/test_studies.py checks the two agree)
    "gap": (1.0, 25.0, True, " m"),
    "fixed_gap": (1.0, 25.0, True, " m"),
}
GAP_GRID_STEP = 1.0  # m
_COUNTS = ("seeds", "workers")  # at least 1
_SEEDS = ("first_seed", "agent_seed")  # at least 0


def _grid_of(name: str) -> str:
    """The setting a study's field holds (its grid ``merge_inflows`` holds ``merge_inflow`` values)."""
    return name[:-1] if name.endswith("s") and name[:-1] in _RANGES else name


def check_study(cfg: object) -> None:
    """Raises ``ValueError`` naming the study's own flag unless the settings the studies share are valid.

    Checked by field name, where the config has the field, before any process or SUMO starts:
    the counts (``seeds``, ``workers``: >= 1), the first seeds (>= 0), each value of a grid
    (``penetration_rates`` in [0, 1], ``merge_inflows`` in [0, 2600] veh/h, ``time_gaps`` and
    ``step_lengths`` > 0 s, ...; an empty grid too) or of a single setting, and ``driver``.

    Examples:
        >>> import dataclasses
        >>> @dataclasses.dataclass
        ... class Study:
        ...     merge_inflows: tuple[float, ...] = (200.0, -5.0)
        ...     seeds: int = 2
        >>> check_study(Study())
        Traceback (most recent call last):
        ...
        ValueError: merge_inflows must hold values in [0, 2600] veh/h, got -5.0 in (200.0, -5.0)
    """
    fields = {name: getattr(cfg, name) for name in dir(cfg) if not name.startswith("_")}
    for name in _COUNTS:
        if isinstance(fields.get(name), int) and fields[name] < 1:
            raise ValueError(f"{name} must be >= 1, got {fields[name]}")
    for name in _SEEDS:
        if isinstance(fields.get(name), int) and fields[name] < 0:
            raise ValueError(f"{name} must be >= 0, got {fields[name]}")
    for name, value in fields.items():
        setting = _grid_of(name)
        if setting not in _RANGES or callable(value):
            continue
        low, high, closed, unit = _RANGES[setting]
        allowed = f"in {'[' if closed else '('}{low:g}, {high:g}]{unit}" if math.isfinite(high) else f"> {low:g}{unit}"
        if setting in ("gap", "fixed_gap"):
            allowed = f"on the grid {low:g}, {low + GAP_GRID_STEP:g}, ..., {high:g}{unit}"
        values = tuple(value) if isinstance(value, (tuple, list)) else (value,)
        if not values:
            raise ValueError(f"{name} must hold at least one value, got ()")
        for v in values:
            number = isinstance(v, (int, float)) and not isinstance(v, bool)
            off_grid = number and setting in ("gap", "fixed_gap") and not float(v / GAP_GRID_STEP).is_integer()
            if not number or not (low <= v if closed else low < v) or not v <= high or off_grid:
                if name == setting:
                    raise ValueError(f"{name} must be {allowed}, got {v!r}")
                raise ValueError(f"{name} must hold values {allowed}, got {v!r} in {values}")
    if isinstance(fields.get("driver"), str):
        HumanDriver.preset(fields["driver"])  # an unknown preset fails here, listing the presets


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
