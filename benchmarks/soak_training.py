"""Soak: one long SAINT-ACC training in one process; resident memory and time per episode reported.

Trains ``--episodes`` episodes with the recipe's loop (``saint_torchrl.method.train``,
no logger, no checkpoint until the end) and samples the process's RSS and the wall time
at every episode end. The replay buffers' storage is allocated up front but its pages
are touched as it fills, so part of the growth is the buffers (printed beside it). The
last line is ``rss_growth_mb=<MB>`` from the end of the warm-up to the end (target < 100).

    python benchmarks/soak_training.py                          # 200 episodes of 7 minutes (~30 min)
    python benchmarks/soak_training.py --episode-length 60      # 200 short episodes (~5 min)
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time

import psutil
import tyro

from saint_torchrl.environment import EPISODE_LENGTH
from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.policy_file import load_checkpoint
from saint_torchrl.method.training import make_replay_buffer


@dataclasses.dataclass
class Config:
    episodes: int = 200  # training episodes in one process
    episode_length: float = EPISODE_LENGTH  # s of simulated time per episode (one decision a second)
    warmup: int = 10  # episodes before the baseline RSS
    seed: int = 5  # seeds torch and the env's episodes


def rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


class EpisodeMeter:
    """A progress bar for ``train`` that records (RSS, wall time) at every episode end."""

    def __init__(self, decisions_per_episode: int):
        self.per_episode, self.frames = decisions_per_episode, 0
        self.samples: list[tuple[float, float]] = []
        self._start = time.perf_counter()

    def __call__(self, **_) -> EpisodeMeter:  # train() builds its bar through this factory
        return self

    def update(self, frames: int) -> None:
        before, self.frames = self.frames // self.per_episode, self.frames + frames
        for _ in range(self.frames // self.per_episode - before):
            self.samples.append((rss_mb(), time.perf_counter() - self._start))

    def set_postfix(self, *args, **kwargs) -> None:
        pass

    def close(self) -> None:
        pass


def main(args: Config) -> None:
    if args.episodes <= args.warmup:
        raise ValueError(f"episodes must be > warmup={args.warmup}, got {args.episodes}")
    decisions = round(args.episode_length)
    meter = EpisodeMeter(decisions)
    with tempfile.TemporaryDirectory() as out:
        cfg = TrainConfig(
            total_frames=args.episodes * decisions,
            episode_length=args.episode_length,
            seed=args.seed,
            out_dir=out,
            logger="none",
            checkpoint_frames=10**9,
            progress=True,
        )
        train(cfg, progress=meter)
        state = load_checkpoint(f"{out}/checkpoint.pt")
    buffer_mb = 0.0  # the bytes of the transitions the replay buffers hold at the end
    for buffer_state in state["buffers"].values():
        buffer = make_replay_buffer()
        buffer.load_state_dict(buffer_state)
        buffer_mb += buffer[: len(buffer)].bytes() / 2**20
    rss = [r for r, _ in meter.samples]
    ends = [t for _, t in meter.samples]
    durations = [b - a for a, b in zip(ends, ends[1:])]
    span = min(20, len(durations) // 2)
    first, last = statistics.median(durations[:span]), statistics.median(durations[-span:])
    baseline = rss[args.warmup - 1]
    print(
        f"episodes={len(rss)} of {decisions} decisions; "
        f"rss after {args.warmup}: {baseline:.1f} MB, end: {rss[-1]:.1f} MB"
    )
    print(f"time per episode: first {span} {first:.2f} s, last {span} {last:.2f} s (ratio {last / first:.2f})")
    print(f"the replay buffers hold {buffer_mb:.1f} MB of transitions at the end (part of the growth)")
    print(f"rss_growth_mb={rss[-1] - baseline:.1f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
