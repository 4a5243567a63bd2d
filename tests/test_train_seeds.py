"""``recipes/train_seeds.py``: the multi-agent configs, one real training published, the training options."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from saint_torchrl.method.marl_settings import MARLPPOConfig

ROOT = Path(__file__).resolve().parents[1]


def train_seeds():
    spec = importlib.util.spec_from_file_location("_train_seeds", ROOT / "recipes" / "train_seeds.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_ippo_and_mappo_trainings_are_multi_agent_runs_named_by_the_algorithm():
    recipe = train_seeds()
    for algorithm in ("ippo", "mappo"):
        cfg = recipe.Config(algorithm=algorithm, methods=("saint", "zhu"), scenarios=("onramp",), seeds=(0, 3))
        runs = recipe.configs(cfg)
        assert all(isinstance(run, MARLPPOConfig) and run.algorithm == algorithm for run in runs)
        assert [Path(run.out_dir).name for run in runs] == [
            f"{algorithm}-onramp-s0",
            f"{algorithm}_zhu-onramp-s0",
            f"{algorithm}-onramp-s3",
            f"{algorithm}_zhu-onramp-s3",
        ]
        assert [(run.method, run.seed) for run in runs] == [("saint", 0), ("zhu", 0), ("saint", 3), ("zhu", 3)]


def test_training_options_reach_every_dqn_config_and_asynchronous_collection_is_dqn_only():
    recipe = train_seeds()
    runs = recipe.configs(recipe.Config(methods=("saint", "zhu"), scenarios=("onramp",), seeds=(1,)))
    assert not any(run.async_collection or run.fused_adam for run in runs)
    for option in ("async_collection", "fused_adam"):
        cfg = recipe.Config(methods=("saint", "zhu"), scenarios=("onramp",), seeds=(1,), **{option: True})
        assert all(getattr(run, option) for run in recipe.configs(cfg))
    with pytest.raises(ValueError, match="async_collection is a DQN setting"):
        recipe.configs(recipe.Config(algorithm="ppo", async_collection=True))


def test_a_mappo_training_runs_in_a_worker_and_is_published(tmp_path):
    command = [sys.executable, str(ROOT / "recipes" / "train_seeds.py"), "--algorithm", "mappo", "--methods", "saint"]
    command += ["--scenarios", "onramp", "--seeds", "1", "--workers", "1", "--total-frames", "840"]
    command += ["--runs-dir", str(tmp_path / "runs"), "--policy-dir", str(tmp_path / "policies")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "mappo-onramp-s1: 840 frames" in done.stdout
    summary = json.loads((tmp_path / "policies" / "mappo-onramp-s1-summary.json").read_text())
    assert summary["frames"] == 840 and summary["algorithm"] == "mappo"
    assert (tmp_path / "policies" / "mappo-onramp-s1-policy.pt").is_file()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert "1 trainings, 1 already finished, 0 to run" in again.stdout  # finished: skipped
