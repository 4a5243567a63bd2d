"""Evaluating one's own agent: a trained file (DQN or PPO, any method) or a Python policy, on paired seeds.

Real SUMO and real trained runs (tiny ones trained here, and the committed PPO agent).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from saint_torchrl.method import TrainConfig, train
from saint_torchrl.reproduction import SweepPlan, build_specs, make_policy
from saint_torchrl.reproduction.evaluation import ConstantActions
from saint_torchrl.reproduction.pipeline import run_plan
from saint_torchrl.reproduction.plan import find_checkpoint, selected_experiments
from saint_torchrl.reproduction.results_file import load_results
from saint_torchrl.reproduction.sweep_plan import CURRENT_AGENTS
from saint_torchrl.reproduction.sweeps import checkpoint_digest

ROOT = Path(__file__).resolve().parents[2]
PPO = ROOT / "docs" / "results" / "ppo-onramp-s0-policy.pt"  # SAINT-ACC trained with PPO, on the on-ramp
OFFRAMP = ROOT / "docs" / "results" / "saint-offramp-s0-policy.pt"  # SAINT-ACC (DQN), on the off-ramp
TINY = dict(total_frames=40, episode_length=20.0, warmup_frames=16, checkpoint_frames=40, logger="none", progress=False)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The harness's tiny agents (saint, zhu) in a checkpoint folder, and a tiny ablation_trained run folder."""
    root = tmp_path_factory.mktemp("agents")
    for method in ("saint", "zhu", "ablation_trained"):
        folder = root / ("own" if method == "ablation_trained" else "committed") / f"{method}-onramp-s0"
        train(TrainConfig(method=method, out_dir=str(folder), **TINY))
    return root


def sweep_plan(runs: Path, out: Path) -> SweepPlan:
    return SweepPlan(
        experiments=("latency",),
        runs=2,
        workers=2,
        episode_length=20.0,
        checkpoint_dir=str(runs / "committed"),
        agent=(f"mine={PPO}", f"held={runs / 'own' / 'ablation_trained-onramp-s0'}"),
        out_dir=str(out),
        spacetime=False,
        progress=False,
    )


@pytest.fixture(scope="module")
def swept(runs, tmp_path_factory):
    plan = sweep_plan(runs, tmp_path_factory.mktemp("sweep"))
    return plan, run_plan(plan)


def test_own_agents_are_methods_of_their_own_on_the_same_seeds(runs, swept):
    plan, result = swept
    rows = list(load_results(Path(plan.out_dir) / "results.jsonl").values())
    assert {r["method"] for r in rows} == {"zhu", "saint", "mine", "held"}
    for method in ("zhu", "saint", "mine", "held"):
        assert sorted(r["seed"] for r in rows if r["method"] == method) == [10_000, 10_001]  # paired
    assert {r["checkpoint_sha"] for r in rows if r["method"] == "mine"} == {checkpoint_digest(PPO)}
    # the harness's runs are the ones a sweep without the agents has: theirs are rows of their own
    without = build_specs(dataclasses.replace(plan, agent=()))["latency"][1]
    assert {s.run_id for s in without} == {r["run_id"] for r in rows if r["method"] in ("zhu", "saint")}
    assert {r["method"] for r in result["summary"]} == {"zhu", "saint", "mine", "held"}
    versus = {(g["method"], g["versus"]) for g in result["gains"]}
    assert {("mine", "zhu"), ("mine", "saint"), ("mine", "held"), ("held", "saint"), ("saint", "mine")} <= versus
    with (Path(plan.out_dir) / "gains.csv").open() as handle:
        assert {"mine", "held", "saint"} == {row["method"] for row in csv.DictReader(handle)}
    assert (Path(plan.out_dir) / "figures" / "fig_latency_cdf.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(result["figures"]) == sorted((Path(plan.out_dir) / "figures").glob("*.png"))  # every one written
    # the tiny agents took 30 gradient steps each; the committed PPO file predates the count (unknown: no caveat)
    assert set(result["caveats"]) == {"saint", "zhu", "held"}
    assert "few gradient steps (acc 30 gradient steps" in result["caveats"]["held"][1]
    assert json.loads((Path(plan.out_dir) / "run_info.json").read_text())["config"]["agent"] == list(plan.agent)


def test_the_command_line_evaluates_an_agent_file_and_prints_its_gains(runs, swept):
    plan, _ = swept  # the same sweep: every run is done, the command summarises
    command = [sys.executable, str(ROOT / "recipes" / "evaluate.py"), "--experiments", "latency", "--runs", "2"]
    command += ["--episode-length", "20", "--checkpoint-dir", plan.checkpoint_dir, "--out-dir", plan.out_dir]
    command += ["--no-spacetime", "--no-progress", "--workers", "1", "--agent", *plan.agent]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    table = result.stdout.splitlines()
    assert any(line.startswith("latency") and " mine " in line for line in table)
    assert any(line.startswith("latency") and " held (!) " in line for line in table)  # barely trained: marked
    assert sum("warning: held" in line for line in result.stderr.splitlines()) == 1  # warned of once
    assert all("[" not in line and "n=2, no CI" in line for line in table if line.startswith("latency"))
    figures = len(list((Path(plan.out_dir) / "figures").glob("*.png")))
    assert f"wrote {figures} figures" in result.stderr
    assert any(line.startswith("gain mine vs zhu") for line in table)
    assert any(line.startswith("gain held vs saint") for line in table)
    assert "SAINT-ACC (PPO) trained on the onramp" in result.stderr  # what the file is, read from it


def test_an_agent_joins_the_experiments_that_evaluate_saint_on_its_training_scenario(caplog):
    onramp, offramp = f"mine={PPO}", f"other={OFFRAMP}"
    selected = selected_experiments(SweepPlan(agent=(onramp,)))
    assert list(selected) == ["penetration_on", "merging", "interval", "latency"]  # not motivation (fixed TTC*)
    assert all(e.agents == ("mine",) and e.methods[-1] == "mine" for e in selected.values())
    both = selected_experiments(SweepPlan(agent=(onramp, offramp)))
    assert {name: e.agents for name, e in both.items() if e.scenario == "offramp"} == {
        "penetration_off": ("other",),
        "exiting": ("other",),
    }
    with caplog.at_level(logging.WARNING):  # named: it joins whatever the scenario, with a word
        named = selected_experiments(SweepPlan(experiments=("exiting",), agent=(onramp,)))
    assert named["exiting"].methods == ("base", "zhu", "saint", "mine")
    assert "trained on the onramp, is evaluated on the offramp" in caplog.text
    with pytest.raises(ValueError, match=r"experiment 'motivation' evaluates \('fixed',\): agents of one's own"):
        selected_experiments(SweepPlan(experiments=("motivation",), agent=(onramp,)))
    with pytest.raises(ValueError, match="agent must be NAME=PATH"):
        SweepPlan(agent=(str(PPO),)).own_agents()
    with pytest.raises(ValueError, match="must not be a method of the harness"):
        SweepPlan(agent=(f"saint={PPO}",)).own_agents()
    with pytest.raises(FileNotFoundError, match="agent 'mine': no trained run at nowhere"):
        selected_experiments(SweepPlan(agent=("mine=nowhere",)))


def test_a_method_an_experiment_lacks_is_an_error_never_a_silent_drop():
    with pytest.raises(ValueError, match=r"'algorithms' evaluates \('zhu', 'saint', 'ppo'\), not \('base',\)"):
        selected_experiments(SweepPlan(experiments=("algorithms",), methods=("ppo", "base")))
    with pytest.raises(ValueError, match=r"evaluates method 'ppo'; these do: \['algorithms'\]"):
        selected_experiments(SweepPlan(methods=("ppo", "base")))  # "all" has no ppo: not dropped either
    # "all" and a method list: the experiments that have none of them are left out, the others keep theirs
    selected = selected_experiments(SweepPlan(methods=("base", "zhu")))
    assert list(selected) == ["penetration_on", "penetration_off", "merging", "exiting", "latency"]
    assert selected["latency"].methods == ("zhu",) and selected["merging"].methods == ("base", "zhu")


def test_a_python_policy_runs_here_known_by_its_name_and_content(runs, tmp_path):
    plan = SweepPlan(
        experiments=("latency",),
        methods=("saint",),
        runs=2,
        workers=2,
        episode_length=20.0,
        checkpoint_dir=str(runs / "committed"),
        out_dir=str(tmp_path),
        spacetime=False,
        progress=False,
    )
    result = run_plan(plan, policies={"gap10": ConstantActions(gap=10.0)})
    results = Path(plan.out_dir) / "results.jsonl"
    rows = list(load_results(results).values())
    assert sorted((r["method"], r["seed"]) for r in rows) == [
        (m, s) for m in ("gap10", "saint") for s in (10_000, 10_001)
    ]
    assert {r["pid"] for r in rows} == {os.getpid()}  # the policy exists in this process only
    assert {(g["method"], g["versus"]) for g in result["gains"]} >= {("gap10", "saint"), ("saint", "gap10")}
    before = results.read_text()
    run_plan(plan, policies={"gap10": ConstantActions(gap=10.0)})  # the same policy again: its runs are done
    assert results.read_text() == before
    run_plan(plan, policies={"gap10": ConstantActions(gap=5.0)})  # another one under the name: new runs
    assert len(load_results(results)) == len(rows) + 2
    with pytest.raises(ValueError, match="run in this process: backend must be 'process'"):
        build_specs(dataclasses.replace(plan, backend="ray"), {"gap10": ConstantActions(gap=10.0)})

    def ids(policy) -> set[str]:
        return {spec.run_id for spec in build_specs(plan, {"mine": policy})["latency"][1] if spec.method == "mine"}

    assert ids(ConstantActions(gap=10.0)) == ids(ConstantActions(gap=10.0)) != ids(ConstantActions(gap=5.0))
    assert ids(lambda td: td) != ids(lambda td: td)  # a lambda does not pickle: never taken for earlier runs
    with pytest.raises(ValueError, match="registered in this process"):
        make_policy("not-registered")
    assert make_policy("mine", PPO) is not None  # a file under a name: the agent as it was trained


def test_a_missing_checkpoint_names_its_folder_how_to_train_it_and_where_else_it_is(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "other").mkdir()
    shutil.copy(OFFRAMP, tmp_path / "other" / OFFRAMP.name)
    plan = SweepPlan(checkpoint_dir=str(tmp_path / "empty"))
    with pytest.raises(FileNotFoundError) as error:
        find_checkpoint(plan, "saint", "offramp")
    message = str(error.value)
    assert f"no saint checkpoint for the offramp in {tmp_path / 'empty'}" in message
    assert f"recipes/saint_acc.py --method saint --scenario offramp --seed 0 --out-dir {tmp_path / 'empty'}" in message
    assert f"recipes/train_seeds.py --scenarios offramp --policy-dir {tmp_path / 'empty'}" in message
    assert f"--checkpoint-dir {os.path.relpath(tmp_path / 'other')}" in message
    with pytest.raises(FileNotFoundError, match="recipes/saint_ppo.py --scenario onramp"):
        find_checkpoint(plan, "ppo", "onramp")


def test_the_default_agents_are_the_current_reports():
    assert SweepPlan().checkpoint_dir == CURRENT_AGENTS == "docs/results/iso-time-gap-segment-delay"
    plan = SweepPlan(checkpoint_dir=str(ROOT / CURRENT_AGENTS))
    assert find_checkpoint(plan, "saint", "onramp").is_file() and find_checkpoint(plan, "zhu", "onramp").is_file()


def test_compare_labels_runs_by_what_they_are_and_trains_at_the_training_rate():
    from saint_torchrl.method.policy_file import load_agents
    from saint_torchrl.reproduction.sweep_plan import trained_label

    _, cfg = load_agents(PPO)
    assert trained_label(cfg["method"], cfg["algorithm"]) == "SAINT-ACC (PPO)"
    result = subprocess.run(
        [sys.executable, str(ROOT / "recipes" / "compare.py"), "--help"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0
    penetration = result.stdout[result.stdout.index("--penetration-rate") :].split("--merge-inflow")[0]
    assert "0.2" in penetration and "0.4" not in penetration


def test_an_agent_path_with_seed_is_one_method_over_the_plans_training_seeds(tmp_path):
    committed = Path(CURRENT_AGENTS)
    pattern = str(committed / "saint-onramp-s{seed}-policy.pt")
    plan = SweepPlan(
        experiments=("penetration_on",),
        methods=("base",),
        penetration_rates=(0.2,),
        runs=4,
        checkpoint_seeds=(0, 1, 2),
        agent=(f"five={pattern}",),
        out_dir=str(tmp_path),
        spacetime=False,
        progress=False,
    )
    _, specs = build_specs(plan)["penetration_on"]
    mine = [spec for spec in specs if spec.method == "five"]
    # run i plays the agent of seed i mod 3, on the traffic seed every method meets in run i
    assert [spec.checkpoint for spec in mine] == [pattern.format(seed=seed) for seed in (0, 1, 2, 0)]
    assert [spec.seed for spec in mine] == [spec.seed for spec in specs if spec.method == "base"]
    missing = dataclasses.replace(plan, checkpoint_seeds=(0, 7))
    with pytest.raises(FileNotFoundError, match=r"agent 'five': no trained run at .*saint-onramp-s7-policy\.pt"):
        build_specs(missing)
    with pytest.raises(ValueError, match=r"\{seed\} is the only placeholder"):
        build_specs(dataclasses.replace(plan, agent=(f"five={committed}/saint-{{scenario}}-s{{seed}}-policy.pt",)))
