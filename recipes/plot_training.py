"""Training curves (the paper's convergence figures) from recipe run directories.

    python recipes/plot_training.py --saint runs/saint-onramp-s0 --zhu runs/zhu-onramp-s0 --out docs/training_onramp.png

Reads the csv logs: episode returns of each agent (TTC and ACC rewards for SAINT-ACC,
the Zhu reward for Zhu) and the per-decision mean speed and near collisions, averaged
per episode (``frames_per_episode`` decisions).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2


def read(run: Path, name: str) -> tuple[list[float], list[float]]:
    files = list((run / "csv").glob(f"*/scalars/{name}.csv"))
    if not files:
        return [], []
    steps, values = [], []
    for line in files[0].read_text().splitlines():
        step, value = line.split(",")
        steps.append(float(step))
        values.append(float(value))
    return steps, values


def per_episode(run: Path, name: str, frames_per_episode: int) -> tuple[list[int], list[float]]:
    steps, values = read(run, name)
    episodes: dict[int, list[float]] = {}
    for step, value in zip(steps, values):
        episodes.setdefault(int((step - 1) // frames_per_episode), []).append(value)
    keys = sorted(episodes)
    return [k + 1 for k in keys], [sum(episodes[k]) / len(episodes[k]) for k in keys]


@dataclasses.dataclass
class Config:
    saint: str  # the SAINT-ACC run directory
    zhu: str = ""  # the Zhu run directory (optional)
    out: str = "docs/training.png"  # the figure
    frames_per_episode: int = 420  # decisions per episode


def main(args: Config) -> None:
    if args.frames_per_episode < 1:
        raise ValueError(f"frames_per_episode must be >= 1, got {args.frames_per_episode}")
    for flag in ("saint", "zhu"):
        run = getattr(args, flag)
        if run and not (Path(run) / "summary.json").is_file():
            raise FileNotFoundError(f"{flag}: no summary.json in {run} (give a run folder of recipes/saint_acc.py)")
    from matplotlib.figure import Figure  # matplotlib loads once there is a figure to draw: not for --help

    runs = {"SAINT-ACC": Path(args.saint), **({"Zhu": Path(args.zhu)} if args.zhu else {})}
    fig = Figure(figsize=(22, 4))
    axes = fig.subplots(1, 5)
    for label, run in runs.items():
        summary = json.loads((run / "summary.json").read_text())
        tag = f"{label} ({summary['episodes']} ep., {summary['wall_time_s'] / 60:.0f} min)"
        if label == "SAINT-ACC":
            steps, values = read(run, "ttc/episode_reward")
            axes[0].plot([s / args.frames_per_episode for s in steps], values, label=tag)
        steps, values = read(run, "acc/episode_reward")
        reward_axis = axes[1] if label == "SAINT-ACC" else axes[2]  # different rewards, own axes
        reward_axis.plot(
            [s / args.frames_per_episode for s in steps],
            values,
            label=tag,
            color="tab:blue" if label == "SAINT-ACC" else "tab:orange",
        )
        for ax, name in ((axes[3], "mean_speed"), (axes[4], "near_collisions")):
            episodes, values = per_episode(run, name, args.frames_per_episode)
            ax.plot(episodes, values, label=label)
    axes[0].set(title="TTC agent: episode return (R_TTC)", xlabel="episode")
    axes[1].set(title="SAINT ACC agent: episode return (R_ACC)", xlabel="episode")
    axes[2].set(title="Zhu ACC agent: episode return (Zhu reward)", xlabel="episode")
    axes[3].set(title="mean speed (m/s), per episode", xlabel="episode")
    axes[4].set(title="near collisions per decision, per episode", xlabel="episode")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
