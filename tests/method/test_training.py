"""Few-hundred-frame training runs on real SUMO, with wandb offline."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import pytest
import torch

from saint_torchrl.environment import MAX_TTC_THRESHOLD, ttc_threshold_of_action
from saint_torchrl.environment.traffic import TTC_FEATURE
from saint_torchrl.method import TrainConfig as Config
from saint_torchrl.method import train
from saint_torchrl.method.policy_file import load_agents, load_checkpoint, load_greedy_policy
from saint_torchrl.method.training import AgentSettings, make_agents, make_env, make_replay_buffer, ttc_transitions

SHORT = dict(total_frames=300, episode_length=60.0, warmup_frames=64, checkpoint_frames=100, progress=False)


@pytest.fixture(autouse=True)
def offline_wandb(monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb-config"))


@pytest.mark.parametrize("method", ["saint", "zhu"])
def test_recipe_logs_metrics_to_csv_and_offline_wandb(method, tmp_path):
    run = train(Config(method=method, out_dir=str(tmp_path / method), logger="both", **SHORT))
    run_dir = Path(run["run_dir"])
    assert run["frames"] == 300 and run["episodes"] == 5
    scalars = run_dir / "csv" / method / "scalars"
    for name in (
        "mean_speed",
        "near_collisions",
        "collisions",
        "mean_abs_accel",
        "frames_per_second",
        "acc/loss",
        "acc/eps",
        "acc/episode_reward",
    ):
        rows = (scalars / f"{name}.csv").read_text().splitlines()
        assert len(rows) >= 5, name
    if method == "saint":
        assert (scalars / "ttc" / "loss.csv").is_file() and (scalars / "ttc" / "episode_reward.csv").is_file()
    else:
        assert not (scalars / "ttc").exists()
    offline = list((run_dir / "wandb").glob("offline-run-*"))
    assert offline and any(offline[0].rglob("*.wandb"))
    assert json.loads((run_dir / "summary.json").read_text())["frames"] == 300
    policy, cfg = load_greedy_policy(run_dir)
    assert cfg["method"] == method


def test_resume_continues_the_step_count(tmp_path):
    out = str(tmp_path / "run")
    train(Config(out_dir=out, logger="csv", **SHORT))
    first = load_checkpoint(Path(out) / "checkpoint.pt")
    eps_before = first["agents"]["acc"]["eps"].item()
    resumed = train(Config(out_dir=out, logger="csv", resume=True, **{**SHORT, "total_frames": 420}))
    state = load_checkpoint(Path(out) / "checkpoint.pt")
    assert resumed["frames"] == 420 and state["frames"] == 420 and state["episodes"] == 7
    assert state["agents"]["acc"]["eps"].item() < eps_before  # the schedule went on, not restarted
    buffer = make_replay_buffer()
    buffer.load_state_dict(state["buffers"]["acc"])
    assert len(buffer) == 420  # the replay buffer was checkpointed and restored, not restarted
    frames = (Path(out) / "csv" / "run" / "scalars" / "episodes.csv").read_text().splitlines()
    assert frames[-1].startswith("420,")


def test_resume_with_another_configuration_is_refused(tmp_path):
    out = str(tmp_path / "run")
    train(Config(out_dir=out, logger="none", **SHORT))
    with pytest.raises(ValueError, match="different configuration.*gamma"):
        train(Config(out_dir=out, logger="none", resume=True, agent=AgentSettings(gamma=0.5), **SHORT))
    # the batch may change on resume, but the frames left must be whole batches of it
    with pytest.raises(ValueError, match=r"holds 300 of total_frames=440, 140 left, got frames_per_batch=40"):
        train(Config(out_dir=out, logger="none", resume=True, **{**SHORT, "total_frames": 440, "frames_per_batch": 40}))


def test_a_run_recorded_with_flat_settings_resumes_and_loads(tmp_path):
    """Runs recorded before ``agent`` was nested (top-level ``hidden``, ``lr``, ...) resume and rebuild."""
    out = tmp_path / "run"
    short = {
        **SHORT,
        "method": "zhu",
        "out_dir": str(out),
        "logger": "none",
        "checkpoint_frames": 60,
        "warmup_frames": 32,
    }
    train(Config(**{**short, "total_frames": 60}))
    path = out / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    flat = {key: value for key, value in state["config"].items() if key != "agent"}
    torch.save({**state, "config": {**flat, **state["config"]["agent"]}}, path)  # as older runs wrote it
    assert load_checkpoint(path)["config"]["agent"] == dataclasses.asdict(AgentSettings())
    agents, cfg = load_agents(path)
    assert cfg["agent"]["lr"] == AgentSettings.lr and sorted(agents) == ["acc"]
    with pytest.raises(ValueError, match="different configuration.*'lr': 0.0001"):
        train(Config(**{**short, "total_frames": 120}, resume=True, agent=AgentSettings(lr=1e-3)))
    resumed = train(Config(**{**short, "total_frames": 120}, resume=True))
    assert resumed["frames"] == 120 and "agent" in torch.load(path, weights_only=True)["config"]


def test_target_network_follows_the_online_normalisation():
    acc = make_agents("zhu", AgentSettings(target_update_episodes=2))["acc"]
    loss = acc.loss
    online = loss.value_network_params
    key = next(k for k, v in online.items(True, True) if "running_mean" in str(k))
    online.get(key).data.fill_(3.0)  # as if the online network had seen data
    acc.target.step()
    assert not torch.equal(loss.target_value_network_params.get(key), online.get(key))
    acc.target.step()  # the 2nd step copies, running statistics included
    assert torch.equal(loss.target_value_network_params.get(key), online.get(key))


def test_resume_without_checkpoint_fails_fast(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(Config(out_dir=str(tmp_path / "none"), resume=True, **SHORT))


def test_bad_config_fails_before_simulation(tmp_path):
    with pytest.raises(ValueError, match="logger must be"):
        train(Config(out_dir=str(tmp_path), logger="tensorboardx", **SHORT))
    with pytest.raises(ValueError, match="penetration_rate must be in"):
        train(Config(out_dir=str(tmp_path), penetration_rate=2.0, **SHORT))


def test_ttc_transitions_aggregate_over_the_ttc_period():
    env = make_env("saint", seed=1, episode_length=12.0, max_vehicles=300)
    try:
        torch.manual_seed(0)
        data = env.rollout(12)
    finally:
        env.close()
    period = ttc_transitions(data, 3, gamma=0.9)
    assert period.shape == (4,)
    rewards = data["next", "ttc", "reward"][:3, 0]
    discounted = rewards[0] + 0.9 * rewards[1] + 0.81 * rewards[2]
    assert torch.allclose(period["next", "ttc", "reward"][0], discounted.reshape(1))
    assert torch.equal(period["next", "observation"][1], data["next", "observation"][5])
    assert torch.equal(period["observation"][2], data["observation"][6])
    with pytest.raises(ValueError, match="multiple of ttc_period"):
        ttc_transitions(data[:10], 3)


def test_hierarchical_keys_flow_through_a_collector():
    from torchrl.collectors import Collector

    env = make_env("saint", seed=2, episode_length=20.0, max_vehicles=300)
    agents = make_agents("saint")
    collector = Collector(
        env, agents.policy, frames_per_batch=10, total_frames=10, auto_register_policy_transforms=False
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
        env.close()
    threshold = data["ttc", "threshold"].squeeze(-1)
    assert torch.allclose(threshold, ttc_threshold_of_action(data["ttc", "action"]))
    assert torch.allclose(data["acc", "observation"][:, TTC_FEATURE], threshold / MAX_TTC_THRESHOLD)
    # the env reports the TTC* in force as feature 11 of the next observation
    assert torch.allclose(data["next", "observation"][:, TTC_FEATURE], threshold / MAX_TTC_THRESHOLD)
    assert data["next", "ttc", "reward"].shape == (10, 1) and data["next", "acc", "reward"].shape == (10, 1)


def test_two_worker_processes_train_reproducibly(tmp_path):
    def run(name):
        return train(
            Config(
                out_dir=str(tmp_path / name),
                logger="csv",
                workers=2,
                frames_per_batch=20,
                **{**SHORT, "total_frames": 240},
            )
        )

    first = run("two")
    assert first["frames"] == 240 and first["episodes"] == 4  # 2 workers x 2 episodes of 60 decisions
    run("again")
    weights = [torch.load(tmp_path / name / "policy.pt", weights_only=False)["actors"] for name in ("two", "again")]
    for agent, tensors in weights[0].items():  # every worker's exploration is seeded
        for key, value in tensors.items():
            assert torch.equal(value, weights[1][agent][key]), (agent, key)
    with pytest.raises(ValueError, match="multiple of workers"):
        Config(workers=2, frames_per_batch=15).validate()


def test_greedy_evaluation_on_paired_seeds(tmp_path):
    from saint_torchrl.reproduction.evaluation import METRICS, RandomActions, base_policy, evaluate

    def make(seed):
        return make_env("saint", seed=seed, episode_length=10.0, max_vehicles=300, keep_traffic=True)

    base = evaluate(make, base_policy, [5, 6])
    again = evaluate(make, base_policy, [5])
    assert [run["seed"] for run in base] == [5, 6]
    assert set(METRICS) | {"ttc_reward", "acc_reward"} <= set(base[0])

    def traffic(run):  # everything but the wall-clock latency
        return {key: value for key, value in run.items() if key != "decision_ms"}

    assert traffic(base[0]) == traffic(again[0])  # the same seed is the same traffic
    random = evaluate(make, RandomActions(0), [5])
    assert random[0]["mean_speed"] > 0


def test_same_seed_same_training_run(tmp_path):
    def weights(name):
        train(Config(out_dir=str(tmp_path / name), logger="none", **{**SHORT, "total_frames": 200}))
        return torch.load(tmp_path / name / "policy.pt", weights_only=False)["actors"]

    first, again = weights("a"), weights("b")
    for agent in ("acc", "ttc"):
        for key, value in first[agent].items():
            assert torch.equal(value, again[agent][key]), (agent, key)


def test_a_training_run_is_the_same_on_the_native_and_libsumo_backends(tmp_path):
    from saint_torchrl.environment.sumo.native import native_built

    if not native_built():
        pytest.skip("the native backend is not built here")

    def weights(backend):
        cfg = Config(out_dir=str(tmp_path / backend), logger="none", sumo_backend=backend, **SHORT)
        train(cfg)
        return torch.load(tmp_path / backend / "policy.pt", weights_only=False)["actors"]

    native, libsumo = weights("native"), weights("libsumo")
    for agent in ("acc", "ttc"):
        for key, value in native[agent].items():
            assert torch.equal(value, libsumo[agent][key]), (agent, key)


class _SideEffect:
    """Unpickling this touches a file: what a crafted policy.pt could do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_policy_files_load_without_running_code(tmp_path):
    from saint_torchrl.reproduction import make_policy

    marker = tmp_path / "ran"
    crafted = tmp_path / "policy.pt"
    torch.save({"config": {}, "frames": 0, "actors": {"acc": _SideEffect(str(marker))}}, crafted)
    with pytest.raises(ValueError, match="refused unread"):
        make_policy("zhu", crafted)
    assert not marker.exists()  # nothing from the file ran
    truncated = tmp_path / "truncated-policy.pt"
    truncated.write_bytes(Path("docs/results/zhu-onramp-s0-policy.pt").read_bytes()[:500])
    with pytest.raises(ValueError, match="truncated-policy.pt is truncated or not a torch file"):
        load_greedy_policy(truncated)
    assert make_policy("zhu", "docs/results/zhu-onramp-s0-policy.pt") is not None  # the committed ones load


def test_checkpoints_load_weights_only(tmp_path):
    out = tmp_path / "run"
    train(Config(out_dir=str(out), logger="none", **{**SHORT, "total_frames": 100}))
    assert load_checkpoint(out / "checkpoint.pt")["frames"] == 100  # a real one loads weights-only
    marker = tmp_path / "ran"
    torch.save({"config": {}, "frames": 0, "agents": _SideEffect(str(marker))}, out / "checkpoint.pt")
    with pytest.raises(ValueError, match="refused unread"):
        train(Config(out_dir=str(out), logger="none", resume=True, **{**SHORT, "total_frames": 200}))
    assert not marker.exists()
    (out / "checkpoint.pt").write_bytes(b"PK\x03\x04 not a whole zip")
    with pytest.raises(ValueError, match="checkpoint.pt is truncated or not a torch file"):
        train(Config(out_dir=str(out), logger="none", resume=True, **{**SHORT, "total_frames": 200}))


def test_a_damaged_checkpoint_names_the_one_kept_before_it(tmp_path):
    from saint_torchrl.method.checkpoints import previous_checkpoint, save_checkpoint

    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"config": {}, "frames": 1, "agents": {}})
    with pytest.raises(ValueError, match="truncated or not a torch file.*earlier copy or start anew"):
        (tmp_path / "lone.pt").write_bytes(b"PK\x03\x04 not a whole zip")
        load_checkpoint(tmp_path / "lone.pt")  # no previous one: the generic remedy
    save_checkpoint(path, {"config": {}, "frames": 2, "agents": {}})
    assert load_checkpoint(previous_checkpoint(path))["frames"] == 1 and load_checkpoint(path)["frames"] == 2
    path.write_bytes(b"PK\x03\x04 not a whole zip")  # damaged after it was written
    with pytest.raises(ValueError, match=r"checkpoint.previous.pt: move it over checkpoint.pt and --resume"):
        load_checkpoint(path)
    os.replace(previous_checkpoint(path), path)
    assert load_checkpoint(path)["frames"] == 1
    assert not list(tmp_path.glob("*.tmp"))


def _fail_at(monkeypatch, intervals: set[int]):
    """SUMO fails (as libsumo would: an exception mid-step) at these run_interval calls of the process."""
    from saint_torchrl.environment.sumo import NativeSimulation, SumoSimulation

    calls = {"n": 0}

    def flaky(real):
        def run(self, record):
            calls["n"] += 1
            if calls["n"] in intervals:
                raise RuntimeError("injected: the simulation died")
            return real(self, record)

        return run

    for backend in (SumoSimulation, NativeSimulation):  # whichever the env runs on
        monkeypatch.setattr(backend, "_run_interval", flaky(backend._run_interval))


def test_a_failed_episode_is_retried_once_then_skipped(tmp_path, monkeypatch):
    # 60-decision episodes: calls 70 and 100 fall in episode 1 and in its retry (given up);
    # episode 2 is calls 101-160, so 215 falls in episode 3, whose retry succeeds
    _fail_at(monkeypatch, {70, 100, 215})
    out = tmp_path / "run"
    summary = train(Config(out_dir=str(out), logger="both", **{**SHORT, "total_frames": 240}))
    failures = summary["failed_episodes"]
    assert len(list((out / "wandb").glob("offline-run-*"))) == 1  # one run logged, retries included
    assert [(f["episode"], f["retried"]) for f in failures] == [(1, True), (1, False), (3, True)]
    assert all(f"episode {f['episode']})" in f["error"] for f in failures)  # the env's own count agrees
    assert all("injected: the simulation died" in f["error"] for f in failures)
    assert summary["frames"] == 240  # the budget is spent all the same
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["failed_episodes"] == failures  # kept for a resume
