"""recipes/watch.py: a video of an evaluation episode through TorchRL's VideoRecorder, with no display; its errors.

Real recipe subprocesses, ``DISPLAY`` unset, wandb offline: the frames land in the CSV
logger's folder and an mp4 in the offline wandb run.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from saint_torchrl.cli import DEBUG_VARIABLE
from saint_torchrl.environment.sumo import EQUIPPED_COLOR

ROOT = Path(__file__).resolve().parents[1]


def run_watch(*args: str, tmp_path: Path) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key not in (DEBUG_VARIABLE, "DISPLAY", "WANDB_API_KEY")}
    env.update(WANDB_MODE="offline", WANDB_CONFIG_DIR=str(tmp_path / "wandb-config"))
    return subprocess.run(
        [sys.executable, str(ROOT / "recipes" / "watch.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
    )


def test_a_video_of_the_episode_lands_in_the_csv_logger_and_in_offline_wandb(tmp_path):
    pytest.importorskip("moviepy", reason="wandb encodes videos with moviepy (the recipes extra)")
    out = tmp_path / "watch"
    done = run_watch("--video", "--video-dir", str(out), "--episode-length", "30", tmp_path=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "recorded 31 frames (1280 x 90 px, 10 a second)" in done.stdout  # the reset's frame and 30 decisions'
    video = torch.load(out / "csv" / "watch-saint-onramp-seed10000" / "videos" / "episode_0.pt")
    assert video.dtype == torch.uint8 and video.shape == (1, 31, 3, 90, 1280)
    last = video[0, -1].permute(1, 2, 0).numpy()
    assert (last == np.array(EQUIPPED_COLOR[:3], np.uint8)).all(-1).sum() > 10  # equipped cars, 40 % of them
    assert not torch.equal(video[0, -1], video[0, -2])  # the traffic moved
    runs = list((out / "wandb").glob("offline-run-*"))
    assert len(runs) == 1
    mp4 = list(runs[0].rglob("*.mp4"))
    assert len(mp4) == 1 and mp4[0].stat().st_size > 1000


def test_its_errors_are_one_line_naming_the_flag(tmp_path):
    cases = {
        ("--video", "--penetration-rate", "1.5"): "error: --penetration-rate must be in [0, 1], got 1.5",
        ("--video", "--screenshot", "x.png"): "error: --screenshot needs sumo-gui, which --video does not run",
        ("--delay-ms", "0"): "error: sumo-gui needs a display: none in $DISPLAY",  # and names --video
    }
    for args, start in cases.items():
        done = run_watch(*args, tmp_path=tmp_path)
        lines = done.stderr.splitlines()
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert len(lines) == 1 and lines[0].startswith(start), done.stderr
    assert lines[0].endswith("here: --video records the episode that way")
