"""The studies' library: check their settings, record a fixed-policy episode, score R_TTC's readings, run a grid.

Each study under ``studies/`` (``ttc_readings.py``, ``calibrate_base.py``, ``acc_collisions.py``,
``step_length.py``, ``time_gap.py``, ``efficiency_readings.py``, ``roundabout_base.py``) is a config,
one episode's row, and its table and figure over these pieces: :func:`check_study` (the settings
they share, named by each study's flags), :func:`fixed_policy` and :func:`record_episode` (one
episode's per-decision traffic), :func:`score_ttc_readings` (R_TTC at every TTC* of the grid from
the recorded counts, with the formula of ``method.ttc_reward_readings.ttc_reward``),
:func:`near_collision_onsets` (``environment.measures.onsets`` over a recording) and
:func:`run_grid` (every episode of a grid in one process pool, the rows in one CSV, read back by
:func:`read_rows`). Importing this module loads no torch, so a study's ``--help`` stays instant:
the functions that simulate or score import it when called.
"""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from saint_torchrl.environment.demand import MAX_LANE_FLOW
from saint_torchrl.environment.vehicles import HumanDriver
from saint_torchrl.method.training_configs import PAPER_ALPHA

if TYPE_CHECKING:  # torch loads in the functions that simulate or score
    import numpy as np
    import torch

__all__ = [
    "RECORDED",
    "check_study",
    "fixed_policy",
    "near_collision_onsets",
    "read_rows",
    "record_episode",
    "run_grid",
    "run_in_processes",
    "score_ttc_readings",
    "ttc_thresholds",
    "write_rows",
]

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

    One SUMO per process (libsumo and the native backend hold one simulation each, one after
    another); spawned, not forked, so a worker starts without the parent's simulation, and
    ``function`` must be importable (a module-level function). ``workers=1`` runs them here,
    one after another: a single spawned worker would only add its start (a fresh interpreter
    importing torch), and the caller holds no simulation while it waits. ``progress`` wraps the
    results as they come, called like ``tqdm(iterable, total=..., desc=...)``.

    Raises:
        ValueError: ``workers`` below 1, before any process starts.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1:
        results: Iterable = (function(*args) for args in arguments)
        if progress is not None:
            results = progress(results, total=len(arguments), desc="episodes")
        return list(results)
    with mp.get_context("spawn").Pool(workers) as pool:
        results = pool.imap(_star, [(function, args) for args in arguments])
        if progress is not None:
            results = progress(results, total=len(arguments), desc="episodes")
        return list(results)


def _star(item: tuple[Callable[..., Any], tuple]) -> Any:
    function, args = item
    return function(*args)


def run_grid(
    function: Callable[..., dict | list[dict]],
    arguments: Sequence[tuple],
    *,
    workers: int,
    path: str | Path | None = None,
    progress: Callable[..., Iterable] | None = None,
) -> list[dict]:
    """A study's grid: ``function(*args)`` per episode in :func:`run_in_processes`, its rows in one CSV.

    ``function`` returns one row (a dict) or a list of them (an episode scored at several
    thresholds); the rows come back in the order of ``arguments`` and, with ``path``, go to
    that CSV through :func:`write_rows`.

    Raises:
        ValueError: ``workers`` below 1, or an empty grid, before any process starts.

    Examples:
        >>> import operator, tempfile
        >>> folder = tempfile.mkdtemp()
        >>> rows = run_grid(dict, [((("a", 1),),), ((("a", 2),),)], workers=1, path=f"{folder}/rows.csv")
        >>> rows, read_rows(f"{folder}/rows.csv") == rows
        ([{'a': 1}, {'a': 2}], True)
    """
    if not arguments:
        raise ValueError("the study's grid is empty: nothing to run")
    results = run_in_processes(function, arguments, workers=workers, progress=progress)
    rows = [row for result in results for row in (result if isinstance(result, list) else [result])]
    if path is not None:
        write_rows(path, rows)
    return rows


def write_rows(path: str | Path, rows: Sequence[dict]) -> Path:
    """Writes ``rows`` (dicts with the same keys) as a CSV, creating the folder; returns the path.

    Every study's CSV goes through here (:func:`run_grid`), and :func:`read_rows` reads it back.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _number(text: str) -> int | float | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a CSV :func:`write_rows` wrote, with their numbers back (int where it reads as one, else float).

    What a study's ``--plot-only`` redraws its table and figure from, without SUMO. Text stays
    text (an empty cell too).

    Raises:
        FileNotFoundError: no such file, naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no study results at {path}: run the study without --plot-only first")
    with open(path, newline="") as handle:
        return [{key: _number(value) for key, value in row.items()} for row in csv.DictReader(handle)]


def fixed_policy(gap: float | None):
    """Base (``None``: no equipped vehicle acts) or every equipped vehicle holding ``gap`` m: the studies' policies.

    Neither reads the traffic, so their TTC* changes nothing in it: one recording serves every TTC*.
    """
    from saint_torchrl.reproduction.evaluation import ConstantActions, base_policy  # torch: when called

    return base_policy if gap is None else ConstantActions(gap=float(gap))


RECORDED = ("time_to_collision", "near_collision", "valid")  # what R_TTC's readings score, beside "vehicle"


def record_episode(
    env, policy, keys: Sequence[str] = RECORDED, *, each: Callable[[Any], None] | None = None
) -> dict[str, torch.Tensor]:
    """Plays one episode of ``policy`` (``evaluation.play_episode``) and keeps each decision's traffic.

    Returns ``keys`` and ``"valid"`` ([D, K, S]: D decisions, K sub-steps), ``"vehicle"`` ([D, S]) and
    ``"collisions"`` ([D], new collisions per decision), cut to the slots ever used (S: the
    last slot that held a vehicle, + 1; the rest hold the env's fills). ``each(td)`` sees every
    decision's tensordict as it comes (a study's other measurements). The env stays open: the
    caller closes it (and may read its simulation's statistics first).
    """
    import torch

    from saint_torchrl.reproduction.evaluation import play_episode

    keys = tuple(dict.fromkeys((*keys, "valid")))  # the slots in use: kept whatever else is
    kept: dict[str, list[torch.Tensor]] = {key: [] for key in (*keys, "vehicle")}
    collisions = []
    for td, _ in play_episode(env, policy):
        traffic = td["next", "traffic"]
        for key in keys:
            kept[key].append(traffic[key].clone())
        kept["vehicle"].append(traffic["vehicle"].clone())
        collisions.append(int(traffic["collisions"].sum()))
        if each is not None:
            each(td)
    out = {key: torch.stack(values) for key, values in kept.items()}
    present = (out["vehicle"] >= 0) | out["valid"].any(1)  # [D, S]: a slot that held a vehicle
    used = max(int(present.any(0).nonzero().max()) + 1 if bool(present.any()) else 0, 1)
    out = {key: value[..., :used] for key, value in out.items()}
    out["collisions"] = torch.tensor(collisions)
    return out


def ttc_thresholds() -> torch.Tensor:
    """The action grid of TTC*, 0..10 s (``environment.actions``)."""
    import torch

    from saint_torchrl.environment.actions import TTC_ACTIONS, ttc_threshold_of_action

    return ttc_threshold_of_action(torch.arange(TTC_ACTIONS))


def score_ttc_readings(
    recording: dict[str, torch.Tensor],
    reading: str,
    thresholds: torch.Tensor | None = None,
    *,
    decision_interval: float | None = None,
    alpha: tuple[float, float, float] = PAPER_ALPHA,
) -> dict[str, np.ndarray]:
    """A recorded episode's totals of FP, FN and TP under ``reading`` at every TTC* of ``thresholds``, and R_TTC.

    The counts are ``method.ttc_reward_readings.score_thresholds``'s, the reward is
    ``method.ttc_reward_readings.ttc_reward`` over them and the episode's collisions (what
    ``TTCReward`` would have summed over the episode at that TTC*). ``thresholds`` defaults to
    :func:`ttc_thresholds`; ``decision_interval`` (s) is what the predictive reading needs.

    Returns:
        ``"fp"``, ``"fn"``, ``"tp"`` (int64) and ``"reward"`` (float64), each ``[len(thresholds)]``.
    """
    from saint_torchrl.method.ttc_reward_readings import score_thresholds, ttc_reward

    thresholds = ttc_thresholds() if thresholds is None else thresholds
    ttc, near, valid, vehicle = (recording[key] for key in (*RECORDED, "vehicle"))
    counts = score_thresholds(reading, ttc, near, valid, vehicle, thresholds, decision_interval=decision_interval)
    exact = type(counts)(*(c.double() for c in counts))  # float64: whole numbers stay exact past 2**24
    reward = ttc_reward(exact, int(recording["collisions"].sum()), alpha)
    fp, fn, tp = (c.numpy() for c in counts)
    return {"fp": fp, "fn": fn, "tp": tp, "reward": reward.numpy()}


def near_collision_onsets(recording: dict[str, torch.Tensor]) -> int:
    """Near-collision events of a recorded episode: ``environment.measures.onsets`` decision after decision.

    As ``evaluation.run_episode`` counts them: a rise of a slot's flag, the first sub-step of
    a decision compared with the slot's last sub-step of the decision before.
    """
    from saint_torchrl.environment import measures

    flags = recording["near_collision"]
    return sum(int(measures.onsets(flags[d], flags[d - 1][-1] if d else None).sum()) for d in range(len(flags)))
