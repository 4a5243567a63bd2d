"""Start-up: how long ``python recipes/<name>.py --help`` takes, per recipe and study, in a fresh interpreter.

Every recipe's ``--help`` runs in a new subprocess ``repeats`` times (round-robin over the
recipes, so that a change of the machine's load falls on all of them), beside three
baselines: the bare interpreter (``python -c pass``), ``import saint_torchrl`` and
``import torch``, the floor of any command that imports torch (which is why ``--help``
must not). Prints the median wall time of each and the load average before and after;
the last line is ``ratio=<the slowest recipe's median --help, in s>`` (target <= 2 s on
a quiet 2-core machine). On a shared machine compare the numbers of one run with each
other, not with another run's.

    python benchmarks/startup.py                         # every recipe, median of 5
    python benchmarks/startup.py --repeats 9 --recipes saint_acc evaluate
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import tyro

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {p.stem: p for folder in ("recipes", "studies") for p in sorted((ROOT / folder).glob("*.py"))}
BASELINES = {
    "python -c pass": ["-c", "pass"],
    "import saint_torchrl": ["-c", "import saint_torchrl"],
    "import torch": ["-c", "import torch"],
}


@dataclasses.dataclass
class Config:
    repeats: int = 5  # fresh interpreters per command; the median is reported
    recipes: tuple[str, ...] = ()  # recipe or study names (saint_acc, ttc_readings, ...); empty: all of them


def seconds(args: list[str]) -> float:
    """Wall time of one fresh ``python <args>``, which must succeed."""
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - start


def load() -> str:
    return " ".join(f"{value:.2f}" for value in os.getloadavg())


def main(cfg: Config) -> None:
    if cfg.repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {cfg.repeats}")
    missing = [name for name in cfg.recipes if name not in SCRIPTS]
    if missing:
        raise FileNotFoundError(f"no recipe or study {', '.join(missing)} in recipes/ or studies/")
    paths = [SCRIPTS[name] for name in cfg.recipes] or list(SCRIPTS.values())
    commands = {**BASELINES, **{f"{p.name} --help": [str(p), "--help"] for p in paths}}
    print(f"{os.cpu_count()} cores, load average (1, 5, 15 min) before: {load()}")
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(cfg.repeats):
        for name, args in commands.items():
            times[name].append(seconds(args))
    median = {name: statistics.median(values) for name, values in times.items()}
    width = max(map(len, commands))
    print(f"{'command':<{width}} {'median s':>9} {'min s':>7} {'max s':>7}  ({cfg.repeats} runs each)")
    for name, values in times.items():
        print(f"{name:<{width}} {median[name]:>9.2f} {min(values):>7.2f} {max(values):>7.2f}")
    slowest = max((name for name in commands if name not in BASELINES), key=median.__getitem__)
    print(f"load average after: {load()}; slowest: {slowest} (target <= 2 s)")
    print(f"ratio={median[slowest]:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
