"""IPPO / MAPPO runs: logged, killed and resumed bit for bit, evaluated by ``evaluate.py --agent`` beside the others."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from saint_torchrl.method.marl_learners import MultiAgentGreedy
from saint_torchrl.method.marl_training import MARLPPOConfig, train_marl_ppo
from saint_torchrl.method.policy_file import load_agents, load_checkpoint
from saint_torchrl.method.training_configs import PPOSettings
from saint_torchrl.reproduction.evaluation import policy_env

ROOT = Path(__file__).resolve().parents[2]
AGENTS_DIR = ROOT / "docs" / "results" / "iso-time-gap-segment-delay"  # the committed SAINT-ACC the agent sits beside
# checkpoints fall on episode ends (20 frames = 1 episode of 20 s): what resuming replays exactly
SETTINGS = dict(
    total_frames=80,
    frames_per_batch=20,
    episode_length=20.0,
    checkpoint_frames=20,
    max_agents=16,
    penetration_rate=0.4,
    progress=False,
    logger="none",
)
AGENT = PPOSettings(epochs=2, minibatch_size=8, hidden=16)
TRAIN = (
    "from saint_torchrl.method.marl_training import MARLPPOConfig, train_marl_ppo\n"
    "from saint_torchrl.method.training_configs import PPOSettings\n"
    "train_marl_ppo(MARLPPOConfig(agent=PPOSettings(epochs=2, minibatch_size=8, hidden=16), **{settings}))"
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A tiny MAPPO run (4 episodes of 20 decisions), logged to csv."""
    out = tmp_path_factory.mktemp("marl") / "mappo"
    cfg = MARLPPOConfig(algorithm="mappo", out_dir=str(out), **{**SETTINGS, "logger": "csv"}, agent=AGENT)
    train_marl_ppo(cfg)
    return out


def test_a_run_logs_the_agents_return_the_cost_and_the_unslotted(trained):
    summary = json.loads((trained / "summary.json").read_text())
    assert summary["algorithm"] == "mappo" and summary["frames"] == 80 and summary["episodes"] == 4
    assert summary["updates"] == {"agents": 4 * 2 * 3}  # 4 batches, 2 epochs of 3 minibatches (8, 8, 4)
    history = summary["episode_rewards"]
    assert len(history) == 4 and {"agents/episode_reward", "episode_cost", "unslotted_total"} <= set(history[0])
    scalars = trained / "csv" / trained.name / "scalars"
    for name in ("agents/episode_reward", "agents/reward", "agents/loss", "episode_cost", "unslotted", "cost"):
        with (scalars / f"{name}.csv").open() as handle:
            rows = list(csv.reader(handle))
        assert [int(row[0]) for row in rows][-1] == 80 and all(torch.isfinite(torch.tensor(float(r[1]))) for r in rows)
    # an agent's return: its vehicle's rewards summed over its trip (some were on the road; 16 slots are plenty)
    assert any(entry["agents/episode_reward"] != 0 for entry in history)
    assert all(entry["unslotted_total"] == 0 for entry in history)


def test_the_policy_file_plays_on_the_multi_agent_env_with_its_slots(trained):
    agents, cfg = load_agents(trained / "policy.pt")
    assert cfg["algorithm"] == "mappo" and cfg["max_agents"] == 16 and cfg["trained_updates"] == {"agents": 24}
    greedy = agents.greedy_policy
    assert isinstance(greedy, MultiAgentGreedy) and greedy.max_agents == 16
    env = policy_env(greedy, seed=3, episode_length=5.0)
    try:
        assert type(env).__name__ == "MultiAgentHighwayEnv" and env.max_agents == 16
        td = greedy(env.reset())
        assert td["agents", "action"].shape == (16,)
    finally:
        env.close()
    # the weights are the trained ones: the checkpoint's actor and the policy file's agree
    checkpoint, _ = load_agents(trained)
    for ours, theirs in zip(greedy.parameters(), checkpoint.greedy_policy.parameters()):
        assert torch.equal(ours, theirs)


def start(out: Path) -> subprocess.Popen:
    settings = {**SETTINGS, "out_dir": str(out), "resume": (out / "checkpoint.pt").is_file()}
    return subprocess.Popen([sys.executable, "-c", TRAIN.format(settings=settings)], stderr=subprocess.DEVNULL)


def test_killed_and_resumed_equals_uninterrupted(tmp_path):
    whole = tmp_path / "whole"
    train_marl_ppo(MARLPPOConfig(out_dir=str(whole), agent=AGENT, **SETTINGS))
    out = tmp_path / "killed"
    checkpoint, writing = out / "checkpoint.pt", out / "checkpoint.pt.tmp"
    process = start(out)
    deadline = time.monotonic() + 180
    while process.poll() is None and not (checkpoint.exists() and not writing.exists()):
        assert time.monotonic() < deadline
        time.sleep(0.002)
    assert process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)  # after its first checkpoint, before its last
    process.wait()
    assert load_checkpoint(checkpoint)["frames"] < SETTINGS["total_frames"]
    assert start(out).wait(300) == 0
    ours, theirs = load_checkpoint(checkpoint), load_checkpoint(whole / "checkpoint.pt")
    assert ours["frames"] == theirs["frames"] == 80 and ours["episodes"] == theirs["episodes"]
    assert torch.equal(ours["torch_rng"], theirs["torch_rng"])
    assert ours["history"] == theirs["history"]  # the logged returns, costs and unslotted counts
    for key in ("returns", "seen"):
        assert torch.equal(ours["episode_tally"][key], theirs["episode_tally"][key])
    for name, tensor in ours["agents"]["agents"]["loss"].items():
        assert torch.equal(tensor, theirs["agents"]["agents"]["loss"][name]), name


def test_evaluate_plays_it_beside_saint_on_the_same_seeds(trained, tmp_path):
    out = tmp_path / "sweep"
    command = [sys.executable, str(ROOT / "recipes" / "evaluate.py"), "--experiments", "penetration_on"]
    command += ["--penetration-rates", "0.2", "0.8", "--methods", "saint", "--runs", "2", "--episode-length", "20"]
    command += ["--checkpoint-dir", str(AGENTS_DIR), "--out-dir", str(out), "--no-spacetime", "--no-progress"]
    command += ["--workers", "1", "--agent", f"mappo={trained / 'policy.pt'}"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "MAPPO (R_ACC per vehicle) trained on the onramp" in result.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    for method in ("saint", "mappo"):
        for x in (0.2, 0.8):
            mine = [r for r in rows if r["method"] == method and r["penetration_rate"] == x]
            assert sorted(r["seed"] for r in mine) == [10_000, 10_001]  # paired with SAINT-ACC's
            assert all({"near_collision_events", "mean_speed", "tet_at_speed"} <= set(r) for r in mine)
    table = result.stdout.splitlines()
    assert any(line.startswith("penetration_on") and " mappo " in line for line in table)
    assert any(line.startswith("gain mappo vs saint") for line in table)
