"""The roundabout's experiment, claim and figures as data: specs build, a missing agent is named (no SUMO)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from saint_torchrl.reproduction import RunSpec, SweepPlan, build_specs, load_results
from saint_torchrl.reproduction.claims import CLAIMS, evaluate_claim, verdict
from saint_torchrl.reproduction.experiments import ENTRY_INFLOWS, EXPERIMENT_NAMES, OPTIONAL_EXPERIMENTS
from saint_torchrl.reproduction.figures import PAPER_FIGURES
from saint_torchrl.reproduction.sweeps import NOT_USED

NAME = "roundabout_entry_flow"


def policies(folder, agents=("saint", "zhu")):
    """Stand-in policy files: building specs only finds and hashes them (nothing loads them)."""
    for agent in agents:
        (folder / f"{agent}-roundabout-s0-policy.pt").write_bytes(agent.encode())
    return folder


def test_the_experiment_builds_its_specs(tmp_path):
    plan = SweepPlan(experiments=(NAME,), runs=2, checkpoint_dir=str(policies(tmp_path)))
    experiment, specs = build_specs(plan)[NAME]
    assert experiment.scenario == "roundabout" and experiment.methods == ("base", "zhu", "saint")
    assert len(specs) == 2 * len(ENTRY_INFLOWS) * 3
    assert {s.entry_inflow for s in specs} == set(ENTRY_INFLOWS) and all(s.entry_inflow == s.x for s in specs)
    assert {s.penetration_rate for s in specs if s.method != "base"} == {plan.penetration_rate}
    assert all(s.merge_inflow == s.exit_inflow == s.mainline_inflow == NOT_USED for s in specs)  # unused here
    assert len({s.run_id for s in specs}) == len(specs)
    assert {s.env_kwargs()["entry_inflow"] for s in specs} == set(ENTRY_INFLOWS)


def test_it_runs_only_when_named():
    assert NAME in OPTIONAL_EXPERIMENTS and NAME not in EXPERIMENT_NAMES
    assert NAME not in SweepPlan().selected()  # "all" needs no roundabout agents
    assert SweepPlan(experiments=("all", NAME)).selected()[-1] == NAME


def test_a_missing_roundabout_policy_is_named(tmp_path):
    plan = SweepPlan(experiments=(NAME,), runs=2, checkpoint_dir=str(policies(tmp_path, ("zhu",))))
    with pytest.raises(FileNotFoundError, match=r"no saint checkpoint for the roundabout.*--scenario roundabout"):
        build_specs(plan)


def test_the_ramps_runs_keep_their_ids():
    # the first row of docs/reproduction/results.jsonl, recorded before the roundabout existed
    settings = dict(experiment="penetration_on", method="base", scenario="onramp", x=0.8, run=0, seed=10000)
    spec = RunSpec.make(**settings, driver="v1", entry_inflow=700.0)
    assert spec.entry_inflow == 0.0 and spec.run_id == "78a0be31d0cc527b"
    roundabout = dict(settings, scenario="roundabout")
    assert RunSpec.make(**roundabout, entry_inflow=300.0).run_id != RunSpec.make(**roundabout).run_id


@pytest.mark.parametrize("sweep", ["docs/reproduction-paper-regime", "docs/reproduction-paper-regime-instantaneous"])
def test_the_committed_roundabout_runs_are_found(sweep):
    # recorded with mainline_inflow hashed, migrated when the roundabout stopped using it (issue 22)
    saved = json.loads((Path(sweep) / "run_info.json").read_text())["config"]
    _, specs = build_specs(SweepPlan.from_dict({**saved, "experiments": [NAME]}))[NAME]
    rows = load_results(Path(sweep) / "results.jsonl")
    assert len(specs) == 600 and all(spec.run_id in rows for spec in specs)
    assert all(rows[spec.run_id]["mainline_inflow"] == NOT_USED for spec in specs)


def test_the_claim_is_a_direction_over_base():
    (claim,) = [c for c in CLAIMS if c.experiment == NAME]
    assert claim.paper is None and claim.versus == "base" and claim.metric == "mean_speed" and claim.sign == 1

    def rows(speeds):
        return [{"seed": seed, "mean_speed": speed} for seed, speed in enumerate(speeds)]

    faster = {(x, "saint"): rows([9.0, 9.5, 9.2, 9.4, 9.1]) for x in (400.0, 800.0)}
    faster |= {(x, "base"): rows([8.0, 8.1, 7.9, 8.2, 8.0]) for x in (400.0, 800.0)}
    assert verdict(claim, evaluate_claim(claim, faster)) == "reproduced"
    assert verdict(claim, evaluate_claim(claim, {})) == "no runs"


def test_its_figures_are_listed():
    figures = {stem: spec for stem, spec in PAPER_FIGURES.items() if spec[0] == NAME}
    assert {spec[1] for spec in figures.values()} == {"mean_speed", "near_collision_events"}
