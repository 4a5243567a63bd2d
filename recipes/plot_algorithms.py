"""Training curves of the same agents under different algorithms (DQN vs PPO), from ``summary.json``.

    python recipes/plot_algorithms.py --runs DQN=docs/results/saint-onramp-s0-summary.json \\
        PPO=docs/results/ppo-onramp-s0-summary.json --out docs/training_dqn_vs_ppo.png

Each run's summary holds the mean episode return of every agent at each batch that
ended an episode (``episode_rewards``); both algorithms optimise SAINT-ACC's own rewards
(R_TTC for the TTC agent, R_ACC for the ACC agent), so the curves share their axes.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2


@dataclasses.dataclass
class Config:
    runs: tuple[str, ...]  # LABEL=path/to/summary.json, one per algorithm
    out: str = "docs/training_dqn_vs_ppo.png"  # the figure
    frames_per_episode: int = 420  # decisions per episode (the x axis is in episodes)


def check(cfg: Config) -> None:
    """Every entry is LABEL=path of a summary.json, and the frames per episode a count, before matplotlib loads."""
    if cfg.frames_per_episode < 1:
        raise ValueError(f"frames_per_episode must be >= 1, got {cfg.frames_per_episode}")
    for entry in cfg.runs:
        label, equals, path = entry.partition("=")
        if not equals or not label or not path:
            raise ValueError(f"runs must be LABEL=path/to/summary.json each, got {entry!r}")
        if not Path(path).is_file():
            raise FileNotFoundError(f"runs: no summary file at {path} (from {entry!r})")


def main(cfg: Config) -> None:
    check(cfg)
    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw: not for --help

    figure = Figure(figsize=(11, 3.8), dpi=110)
    axes = dict(zip(("ttc", "acc"), figure.subplots(1, 2), strict=True))
    for entry in cfg.runs:
        label, _, path = entry.partition("=")
        summary = json.loads(Path(path).read_text())
        history = summary["episode_rewards"]
        tag = f"{label} ({summary['frames']} decisions, {summary['wall_time_s'] / 60:.0f} min)"
        for agent, axis in axes.items():
            points = [
                (row["frames"] / cfg.frames_per_episode, row[f"{agent}/episode_reward"])
                for row in history
                if f"{agent}/episode_reward" in row
            ]
            if points:
                axis.plot(*zip(*points, strict=True), label=tag)
    axes["ttc"].set(title="TTC agent: episode return (R_TTC)", xlabel="episode")
    axes["acc"].set(title="ACC agent: episode return (R_ACC)", xlabel="episode")
    for axis in axes.values():
        axis.legend(fontsize=8)
        axis.grid(alpha=0.3)
    figure.tight_layout()
    Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(cfg.out)
    print(f"wrote {cfg.out}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
