"""What ``render_mode="rgb_array"`` costs: milliseconds per frame beside the decision it draws.

One episode on the on-ramp (40 % equipped, 1800 veh/h merging: the congestion of
``recipes/watch.py``) with a ``render()`` after every decision, on each backend. Prints
per backend the median ms of a decision (``env.step``), of a frame (``render()``: the
placements read from SUMO and the drawing) and of the drawing alone, with the vehicles in
the network; the last line is ``ratio=`` a frame's median over a decision's on the default
backend (target <= 0.5: recording every decision costs at most half the episode again).

    python benchmarks/render_speed.py
    python benchmarks/render_speed.py --episode-length 120 --size 1920 1080
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import torch
import tyro

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.sumo import DEFAULT_BACKEND


@dataclasses.dataclass
class Config:
    episode_length: float = 420.0  # s of simulated time (a frame per 1 s decision)
    size: tuple[int, int] = (1280, 720)  # the largest frame (width, height) in px
    backends: tuple[str, ...] = (DEFAULT_BACKEND, "libsumo")  # each timed in turn ("native" where it is built)
    seed: int = 10_000  # traffic seed


def time_backend(cfg: Config, backend: str) -> tuple[float, float, float, float]:
    """Median ms of a decision, a frame and a drawing; mean vehicles in the network."""
    env = SumoHighwayEnv(
        "onramp",
        backend=backend,
        penetration_rate=0.4,
        merge_inflow=1800.0,
        seed=cfg.seed,
        episode_length=cfg.episode_length,
        render_mode="rgb_array",
        render_size=cfg.size,
    )
    steps, frames, drawings, vehicles = [], [], [], []
    try:
        td = env.reset()
        renderer = env._view.renderer  # pyright: ignore[reportAttributeAccessIssue]
        while True:
            td["acc", "action"], td["ttc", "action"] = torch.tensor(9), torch.tensor(8)
            start = time.perf_counter()
            out = env.step(td)
            steps.append(time.perf_counter() - start)
            start = time.perf_counter()
            env.render()
            frames.append(time.perf_counter() - start)
            placements = env.simulation.vehicle_placements()
            start = time.perf_counter()
            renderer.draw(placements)
            drawings.append(time.perf_counter() - start)
            vehicles.append(len(placements))
            if bool(out["next", "done"]):
                break
            td = out["next"]
    finally:
        env.close()
    return (
        statistics.median(steps) * 1e3,
        statistics.median(frames) * 1e3,
        statistics.median(drawings) * 1e3,
        statistics.fmean(vehicles),
    )


def main(cfg: Config) -> None:
    ratios = {}
    for backend in dict.fromkeys(cfg.backends):
        step, frame, drawing, vehicles = time_backend(cfg, backend)
        ratios[backend] = frame / step
        print(
            f"{backend}: decision {step:.2f} ms, frame {frame:.2f} ms (drawing {drawing:.2f} ms), "
            f"{vehicles:.0f} vehicles on average, frame/decision {frame / step:.2f}"
        )
    print(f"ratio={ratios.get(DEFAULT_BACKEND, next(iter(ratios.values()))):.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
