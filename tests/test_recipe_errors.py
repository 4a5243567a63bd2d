"""Every recipe and study answers a bad value with one ``error:`` line that names its own flag, before any SUMO starts.

One bad value per script of ``recipes/`` and ``studies/``, each run as the user would run it (a
subprocess); the table must cover every one but ``recipes/watch.py`` (its display handling is
tested with it), so a new recipe or study comes with its case. None of them simulates: each is
refused by the script's or the package's checks first, most of them before torch loads.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from saint_torchrl.cli import DEBUG_VARIABLE

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {path.stem: path for path in [*ROOT.glob("recipes/*.py"), *ROOT.glob("studies/*.py")]}

# recipe or study -> (its arguments with one bad value, the flag the error line must name, what else it must say)
BAD_VALUES = {
    "acc_collisions": (("--seeds", "0"), "seeds", ">= 1"),
    "calibrate_base": (("--workers", "0"), "workers", ">= 1"),
    "compare": (("--train-frames", "-5"), "train_frames", ">= 1, got -5"),
    "constrained": (("--cost-limits", "4000", "-1"), "cost_limits", ">= 0, got (4000.0, -1.0)"),
    "multi_agent": (("--versus", "saint", "qmix"), "versus must name methods or agents", "got ['qmix']"),
    "efficiency_readings": (("--gaps", "1", "30"), "gaps", "got 30.0"),
    "evaluate": (("--runs", "0"), "runs", "got 0"),
    "marl_ppo": (("--max-agents", "0"), "max_agents", "integer >= 1 (agent slots), got 0"),
    "plot_algorithms": (("--runs", "DQN"), "runs", "LABEL=path"),
    "plot_training": (("--saint", "no-such-run"), "saint", "no-such-run"),
    "policy_actions": (("--bins", "0"), "bins", ">= 1"),
    "power": (("--power", "1.5"), "power", "(0, 1)"),
    "ppo_lagrangian": (("--cost-limit", "-1"), "cost_limit", ">= 0, got -1.0"),
    "report": (("--results", "no-such-sweep"), "results", "no-such-sweep/run_info.json"),
    "rollout": (("--fixed-gap", "40"), "fixed_gap", "got 40.0"),
    "roundabout_base": (("--entry-inflows", "200", "-1"), "entry_inflows", "got -1.0"),
    "safety_report": (("--results", "no-such-sweep"), "results", "no-such-sweep/run_info.json"),
    "saint_acc": (("--total-frames", "10"), "total_frames", "warmup_frames=256"),
    "saint_ppo": (("--total-frames", "600"), "total_frames", "use 840"),
    "step_length": (("--step-lengths", "0.3"), "step_lengths", "0.3"),
    "time_gap": (("--time-gaps", "0.6", "-1"), "time_gaps", "got -1.0"),
    "train_seeds": (("--workers", "0"), "workers", ">= 1"),
    "training_options": (("--agent", "mine=x.pt"), "agent names must be <method>-<option>", "got ['mine']"),
    "ttc_readings": (("--penetration-rates", "0.2", "1.5"), "penetration_rates", "got 1.5"),
    "zhu": (("--total-frames", "100"), "total_frames", "use total_frames >= 260"),
}


def test_every_recipe_and_study_has_a_bad_value_case():
    assert {"ttc_readings", "calibrate_base", "saint_acc"} <= set(SCRIPTS)  # both folders are seen
    assert set(BAD_VALUES) == set(SCRIPTS) - {"watch"}


@pytest.mark.parametrize("name", sorted(BAD_VALUES))
def test_a_bad_value_is_one_error_line_naming_the_recipes_flag(name, tmp_path):
    args, flag, detail = BAD_VALUES[name]
    assert_one_error_line(name, args, flag, detail, tmp_path)


def assert_one_error_line(name: str, args: tuple[str, ...], flag: str, detail: str, cwd: Path) -> None:
    """Run the recipe as a user would; it must exit 2 with one ``error:`` line naming ``flag``."""
    env = {key: value for key, value in os.environ.items() if key not in (DEBUG_VARIABLE, "RL_LOGGING_LEVEL")}
    done = subprocess.run(
        [sys.executable, str(SCRIPTS[name]), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,  # a check that came too late would write its outputs here, not into the checkout
        timeout=300,
    )
    lines = done.stderr.splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and done.stdout == ""
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr[-2000:]
    assert flag in lines[0] and detail in lines[0], lines[0]


# further bad values of one recipe's flags that its single case above does not reach
MORE_BAD_VALUES = {
    "train_seeds --algorithm": ("train_seeds", ("--algorithm", "sac"), "algorithm", "got 'sac'"),
    "train_seeds --cost-limit": (
        "train_seeds",
        ("--algorithm", "ppo_lagrangian", "--cost-limit", "-3"),
        "cost_limit",
        ">= 0, got -3.0",
    ),
    "multi_agent --agent": (
        "multi_agent",
        ("--agent", "mine=no/such/policy.pt", "--versus", "saint"),
        "agent 'mine'",
        "no trained run at no/such/policy.pt",
    ),
    "train_seeds --algorithm ippo": (
        "train_seeds",
        ("--algorithm", "ippo", "--methods", "saint_drac"),
        "method must be one of saint, zhu",
        "got 'saint_drac'",
    ),
}


@pytest.mark.parametrize("case", sorted(MORE_BAD_VALUES))
def test_more_bad_values_are_one_error_line_naming_the_flag(case, tmp_path):
    assert_one_error_line(*MORE_BAD_VALUES[case], tmp_path)
