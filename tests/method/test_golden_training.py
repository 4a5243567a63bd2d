"""Golden training: short fixed-seed runs of each recipe, their final state pinned by digest.

The digests in ``golden_training.json`` are of what a run leaves behind: every agent's weights
(online and target networks, the batch-norm statistics), its optimiser's state, the
exploration's epsilon, torch's generator at the end (which sees every random draw: the
replay samples, the exploration, PPO's minibatch shuffles) and the logged losses. A change
that makes the training cheaper without changing its arithmetic leaves them alone; one that
reorders a floating-point sum, draws its random numbers otherwise or changes a default moves
them, key by key.

They were taken with the default settings at the commit before the update was made cheaper
(issue 28), on x86-64 with torch's CPU build. Floating-point results may differ with another
instruction set or torch release, so the file records the platform that took them (``_platform``:
machine, torch's CPU capability, torch's version) and the test skips, saying why, on another one
(``test_the_cheap_update_is_the_reference_update`` in ``test_update.py`` compares the two code
paths in one process and holds everywhere). Regenerate on purpose with
``SAINT_TORCHRL_UPDATE_GOLDEN=1 python -m pytest tests/method/test_golden_training.py`` and say
in ``CHANGELOG.md`` why the training moved.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
from pathlib import Path

import pytest
import torch

from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.policy_file import load_checkpoint
from saint_torchrl.method.ppo import PPOConfig, train_ppo

GOLDEN = Path(__file__).with_name("golden_training.json")
UPDATE = os.environ.get("SAINT_TORCHRL_UPDATE_GOLDEN") == "1"
RUNS = {
    "dqn-saint": (train, TrainConfig, dict(method="saint", total_frames=240, warmup_frames=64)),
    "dqn-zhu": (train, TrainConfig, dict(method="zhu", total_frames=180, warmup_frames=64)),
    "ppo-saint": (train_ppo, PPOConfig, dict(method="saint", total_frames=240, frames_per_batch=120)),
}
COMMON = dict(episode_length=60.0, seed=5, checkpoint_frames=10**9, progress=False)


def this_platform() -> dict[str, str]:
    """What a floating-point digest depends on besides the code."""
    return {
        "machine": platform.machine(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch": torch.__version__,
    }


def digest(value) -> str:
    if isinstance(value, torch.Tensor):
        data = value.detach().contiguous().cpu().numpy().tobytes()
    else:
        data = json.dumps(value, sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def flatten(state, prefix: str = "") -> dict:
    """A nested state (dicts, lists, tensors, numbers) as ``{"a/b/0": leaf}``."""
    if isinstance(state, dict):
        out = {}
        for key, value in state.items():
            out.update(flatten(value, f"{prefix}/{key}" if prefix else str(key)))
        return out
    if isinstance(state, (list, tuple)) and any(isinstance(v, (dict, list, tuple, torch.Tensor)) for v in state):
        out = {}
        for i, value in enumerate(state):
            out.update(flatten(value, f"{prefix}/{i}"))
        return out
    return {prefix: state}


def losses(run_dir: Path) -> dict[str, list[str]]:
    """The logged loss values, as the csv has them."""
    out = {}
    scalars = run_dir / "csv" / run_dir.name / "scalars"
    for path in sorted(scalars.rglob("*loss*.csv")):
        with path.open() as file:
            out[str(path.relative_to(scalars))] = [row[1] for row in csv.reader(file)]
    return out


def run_digests(name: str, out: Path) -> dict[str, str]:
    trainer, config, settings = RUNS[name]
    run_dir = out / name
    trainer(config(out_dir=str(run_dir), logger="csv", **COMMON, **settings))
    state = load_checkpoint(run_dir / "checkpoint.pt")
    digests = {f"agents/{key}": digest(value) for key, value in flatten(state["agents"]).items()}
    digests["torch_rng"] = digest(state["torch_rng"])
    digests["losses"] = digest(losses(run_dir))
    return digests


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_fixed_seed_training_is_pinned(name, tmp_path):
    golden = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
    if not UPDATE and golden["_platform"] != this_platform():
        pytest.skip(f"digests taken on {golden['_platform']}, this is {this_platform()}")
    actual = run_digests(name, tmp_path)
    if UPDATE:
        golden[name] = actual
        golden["_platform"] = this_platform()
        GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
        return
    expected = golden[name]
    assert actual.keys() == expected.keys()
    moved = sorted(key for key in expected if actual[key] != expected[key])
    assert not moved, (
        f"the {name} training at seed {COMMON['seed']} moved in {moved}: if that is meant, regenerate "
        f"{GOLDEN.name} (SAINT_TORCHRL_UPDATE_GOLDEN=1) and say why in CHANGELOG.md"
    )
