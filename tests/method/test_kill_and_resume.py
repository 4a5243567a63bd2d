"""A training killed with SIGKILL (mid-checkpoint too) and resumed ends bit-identical to one never interrupted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.policy_file import load_checkpoint
from saint_torchrl.method.training import make_replay_buffer

# checkpoints fall on episode ends (120 frames = 2 episodes of 60): what resuming replays exactly
SETTINGS = dict(
    total_frames=360, episode_length=60.0, warmup_frames=64, checkpoint_frames=120, progress=False, logger="none"
)
TRAIN = "from saint_torchrl.method import TrainConfig, train; train(TrainConfig(**{settings}))"


def start(out: Path) -> subprocess.Popen:
    settings = {**SETTINGS, "out_dir": str(out), "resume": (out / "checkpoint.pt").is_file()}
    return subprocess.Popen([sys.executable, "-c", TRAIN.format(settings=settings)], stderr=subprocess.DEVNULL)


def kill_when(process: subprocess.Popen, ready, timeout: float = 120.0) -> bool:
    """SIGKILL ``process`` as soon as ``ready()``; False if it ended first."""
    deadline = time.monotonic() + timeout
    while process.poll() is None and time.monotonic() < deadline:
        if ready():
            os.kill(process.pid, signal.SIGKILL)
            process.wait()
            return True
        time.sleep(0.002)
    return False


def filled(state: dict) -> dict:
    """What a checkpoint holds that the run's future depends on (replay storage: its filled part only)."""
    out = {"frames": state["frames"], "episodes": state["episodes"], "rng": state["torch_rng"]}
    out["agents"] = state["agents"]
    for name, buffer_state in state["buffers"].items():
        buffer = make_replay_buffer()
        buffer.load_state_dict(buffer_state)
        out[f"buffer/{name}"] = buffer[: len(buffer)]
    return out


def assert_same(a, b, where=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif hasattr(a, "keys"):  # a tensordict
        assert set(a.keys(True, True)) == set(b.keys(True, True)), where
        for key in a.keys(True, True):
            assert torch.equal(a.get(key), b.get(key)), f"{where}/{key}"
    else:
        assert a == b, where


def test_killed_and_resumed_equals_uninterrupted(tmp_path):
    whole = tmp_path / "whole"
    train(TrainConfig(**SETTINGS, out_dir=str(whole)))

    out = tmp_path / "killed"
    checkpoint, writing = out / "checkpoint.pt", out / "checkpoint.pt.tmp"
    kills = [
        lambda: writing.exists(),  # in the middle of writing the first checkpoint
        lambda: checkpoint.exists() and not writing.exists(),  # between checkpoints, after the first
        lambda: writing.exists() and checkpoint.exists(),  # mid-way through a later checkpoint
    ]
    killed = 0
    for ready in kills:
        killed += kill_when(start(out), ready)
    assert killed == len(kills)
    final = start(out)
    assert final.wait(300) == 0
    assert_same(filled(load_checkpoint(whole / "checkpoint.pt")), filled(load_checkpoint(checkpoint)))
