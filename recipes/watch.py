"""Watch a trained SAINT-ACC (or Zhu, or Base) drive in sumo-gui and take screenshots, or record it as a video.

    python recipes/watch.py                                             # SAINT-ACC on the on-ramp
    python recipes/watch.py --method zhu --checkpoint docs/results/paper-regime-event/zhu-onramp-s0-policy.pt
    python recipes/watch.py --screenshot docs/sumo-gui-onramp.png --screenshot-at 150 --delay-ms 0
    python recipes/watch.py --video --video-dir runs/watch              # no display needed

Equipped vehicles are red, the others yellow. sumo-gui needs a display: on a machine
without one, run it under Xvfb (``xvfb-run -a python recipes/watch.py ...``, Debian's
``xvfb`` package). ``--screenshot`` saves the view at decision ``--screenshot-at`` with
SUMO's own screenshot command; ``--quit-after-screenshot`` ends the episode there.

``--video`` needs no display and no sumo-gui: the env draws each decision top-down in numpy
(``render_mode="rgb_array"``), ``FramePixels`` (TorchRL's ``PixelRenderTransform``) puts
each frame in the tensordict and TorchRL's ``VideoRecorder`` records the episode, a frame
per decision, to a CSV logger (``<video-dir>/csv/<name>/videos/episode_0.pt``: the uint8
frames, ``[1, T, 3, H, W]``, read back with ``torch.load``) and to wandb (offline without
an API key: ``<video-dir>/wandb/offline-run-*``, an mp4 that wandb encodes with moviepy).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import re
import time

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2

VIEW = "View #0"
METHODS = ("saint", "zhu", "base")
VIDEO_LOGGERS = ("csv", "wandb", "both")
SUMO_GUI_FLAGS = ("screenshot", "quit_after_screenshot")  # what --video, which runs no sumo-gui, cannot do


@dataclasses.dataclass
class Config:
    method: str = "saint"  # "saint", "zhu" or "base" (no equipped vehicle)
    checkpoint: str = "docs/results/paper-regime-predictive/saint-onramp-s0-policy.pt"  # saint or zhu policy
    scenario: str = "onramp"  # "onramp", "offramp" or "roundabout"
    penetration_rate: float = 0.4  # share of equipped vehicles (Base: 0)
    merge_inflow: float = 1800.0  # veh/h: heavy merging, the congestion the agents face
    seed: int = 10_000  # traffic seed
    episode_length: float = 420.0  # s of simulated time
    delay_ms: int = 50  # sumo-gui: wall time between decisions, so a person can follow (--video: none)
    zoom: float = 230.0  # sumo-gui zoom (%)
    center: tuple[float, float] = (700.0, -20.0)  # network coordinates (m) the view is centred on
    screenshot: str = ""  # a .png to save the view to (empty: none)
    screenshot_at: int = 150  # the decision whose view (at its end) is saved; at least 2
    quit_after_screenshot: bool = False  # end the episode once the screenshot is saved
    video: bool = False  # record the episode top-down (no display, no sumo-gui) with TorchRL's VideoRecorder
    video_dir: str = "runs/watch"  # --video: where the CSV logger (csv/) and wandb (wandb/) write
    video_logger: str = "both"  # --video: "csv", "wandb" (offline without an API key) or "both"
    video_fps: int = 10  # --video: frames a second; one frame per decision (1 s of traffic): 10x real time
    video_size: tuple[int, int] = (1280, 720)  # --video: the largest frame (width, height) in px
    video_region: tuple[float, ...] = ()  # --video: x_min y_min x_max y_max (network m) to draw; empty: all


def check(cfg: Config) -> None:
    """Every flag this recipe reads itself, before any SUMO starts (the env checks the traffic flags)."""
    if cfg.method not in METHODS:
        raise ValueError(f"--method must be one of {METHODS}, got {cfg.method!r}")
    if cfg.delay_ms < 0:
        raise ValueError(f"--delay-ms must be >= 0, got {cfg.delay_ms}")
    if not cfg.zoom > 0:
        raise ValueError(f"--zoom must be > 0 %, got {cfg.zoom}")
    if cfg.screenshot and cfg.screenshot_at < 2:
        raise ValueError(f"--screenshot-at must be >= 2 (SUMO writes it a decision later), got {cfg.screenshot_at}")
    if not cfg.video:
        from saint_torchrl.environment.sumo.display import DisplayUnavailable, check_display

        try:
            check_display("sumo-gui", virtual=False)
        except DisplayUnavailable as error:
            raise ValueError(f"{error}; here: --video records the episode that way") from None
        return
    for name in SUMO_GUI_FLAGS:
        if getattr(cfg, name):
            raise ValueError(f"--{flag(name)} needs sumo-gui, which --video does not run: pass one of the two")
    if cfg.video_logger not in VIDEO_LOGGERS:
        raise ValueError(f"--video-logger must be one of {VIDEO_LOGGERS}, got {cfg.video_logger!r}")
    if cfg.video_fps < 1:
        raise ValueError(f"--video-fps must be >= 1, got {cfg.video_fps}")
    if cfg.video_region and len(cfg.video_region) != 4:
        raise ValueError(f"--video-region must be four numbers, x_min y_min x_max y_max (m), got {cfg.video_region}")
    if cfg.video_logger != "csv" and importlib.util.find_spec("moviepy") is None:
        raise ValueError(
            f"--video-logger {cfg.video_logger} needs moviepy, with which wandb encodes the video: "
            "pip install 'saint-torchrl[recipes]' (or moviepy), or pass --video-logger csv"
        )


def flag(name: str) -> str:
    return name.replace("_", "-")


def as_flag(error: ValueError) -> ValueError:
    """The package's message about one of this recipe's fields, naming its flag (``seed`` -> ``--seed``)."""
    message = str(error)
    field = re.match(r"\(?([a-z_]+) ", message)
    if field and field.group(1) in {f.name for f in dataclasses.fields(Config)}:
        message = message.replace(field.group(1), f"--{flag(field.group(1))}", 1)
    return ValueError(message)


def video_loggers(cfg: Config, name: str) -> list:
    """The --video loggers: TorchRL's CSVLogger (frames as a .pt: no video library) and WandbLogger (an mp4)."""
    from torchrl.record import CSVLogger

    from saint_torchrl.method.runs import wandb_logger

    loggers = []
    if cfg.video_logger in ("csv", "both"):
        # "pt": the frames exactly, with nothing to install; the CSV logger's "mp4" needs torchcodec
        loggers.append(CSVLogger(name, log_dir=os.path.join(cfg.video_dir, "csv"), video_format="pt"))
    if cfg.video_logger in ("wandb", "both"):
        loggers.append(wandb_logger(name, cfg.video_dir, dataclasses.asdict(cfg)))  # offline without an API key
    return loggers


def record(cfg: Config, policy, env_kwargs: dict) -> None:
    """One episode top-down, a frame per decision, through TorchRL's recorders into every --video logger."""
    from torchrl.envs import Compose, TransformedEnv
    from torchrl.record import VideoRecorder

    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment.render_modes import FramePixels
    from saint_torchrl.reproduction import play_episode

    name = f"watch-{cfg.method}-{cfg.scenario}-seed{cfg.seed}"
    base = SumoHighwayEnv(
        **env_kwargs,
        render_mode="rgb_array",
        render_size=cfg.video_size,
        render_region=tuple(cfg.video_region) if cfg.video_region else None,
    )
    loggers = video_loggers(cfg, name)
    recorders = [VideoRecorder(logger, tag="episode", skip=1, fps=cfg.video_fps) for logger in loggers]
    env = TransformedEnv(base, Compose(FramePixels(), *recorders))
    try:
        decisions = sum(1 for _ in play_episode(env, policy))
        for recorder in recorders:
            recorder.dump()
    finally:
        env.close()
        for logger in loggers:
            if hasattr(logger, "experiment") and hasattr(logger.experiment, "finish"):
                logger.experiment.finish()  # wandb writes the video out
    height, width, _ = base.render().shape
    print(f"recorded {decisions + 1} frames ({width} x {height} px, {cfg.video_fps} a second) to {cfg.video_dir}")


def watch(cfg: Config, policy, env_kwargs: dict) -> None:
    """One episode in sumo-gui, with the screenshot asked for."""
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import play_episode

    env = SumoHighwayEnv(**env_kwargs, backend="traci", gui=True)
    try:
        for decision, _ in enumerate(play_episode(env, policy), 1):
            if decision == 1:
                env.simulation.set_gui_view(zoom=cfg.zoom, offset=cfg.center, view=VIEW)
            if cfg.screenshot and decision == cfg.screenshot_at - 1:
                # SUMO writes it at the end of the next decision's interval
                env.simulation.request_screenshot(cfg.screenshot, VIEW)
            if cfg.screenshot and decision == cfg.screenshot_at and cfg.quit_after_screenshot:
                print(f"saved {cfg.screenshot} at decision {decision}")
                break
            time.sleep(cfg.delay_ms / 1000)
    finally:
        env.close()


def main(cfg: Config) -> None:
    check(cfg)
    # torch and TorchRL load here, once the command line is parsed: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import make_policy

    env_kwargs = dict(
        scenario=cfg.scenario,
        penetration_rate=0.0 if cfg.method == "base" else cfg.penetration_rate,
        merge_inflow=cfg.merge_inflow,
        seed=cfg.seed,
        episode_length=cfg.episode_length,
    )
    try:
        SumoHighwayEnv(**env_kwargs).close()  # every traffic flag checked (no SUMO starts) before the policy loads
        policy = make_policy(cfg.method, cfg.checkpoint if cfg.method != "base" else None)
    except ValueError as error:
        raise as_flag(error) from None
    (record if cfg.video else watch)(cfg, policy, env_kwargs)


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
