"""The recipes and studies fail like command-line tools: a bad value is one line on stderr and exit status 2.

Real recipe subprocesses with bad values (none trains: every value here is refused before
the first SUMO step), the debug switch that brings the traceback back, the whole-batch
budget rule, and the entry point's own rules (what counts as a bad input, where logs go).
"""

from __future__ import annotations

import ast
import concurrent.futures
import logging
import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from saint_torchrl.cli import DEBUG_VARIABLE, BadInputExit, recipe
from saint_torchrl.method.training_configs import PPOConfig, TrainConfig, held_threshold

ROOT = Path(__file__).resolve().parents[1]
RECIPES = sorted([*ROOT.glob("recipes/*.py"), *ROOT.glob("studies/*.py")])


def run_recipe(name: str, *args: str, debug: bool = False) -> subprocess.CompletedProcess:
    """Runs ``recipes/<name>.py`` or ``studies/<name>.py`` as the user would."""
    env = {key: value for key, value in os.environ.items() if key not in (DEBUG_VARIABLE, "RL_LOGGING_LEVEL")}
    if debug:
        env[DEBUG_VARIABLE] = "1"
    return subprocess.run(
        [sys.executable, str(next(path for path in RECIPES if path.stem == name)), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def assert_one_line_error(done: subprocess.CompletedProcess, *names: str) -> str:
    """Exit status 2, nothing on stdout, one ``error: ...`` line on stderr naming ``names``; the line."""
    lines = done.stderr.splitlines()
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    assert all(name in lines[0] for name in names), lines[0]
    return lines[0]


def test_a_bad_value_is_one_line_and_makes_no_run_folder(tmp_path):
    out = tmp_path / "run"
    done = run_recipe("saint_acc", "--penetration-rate", "1.5", "--out-dir", str(out), "--logger", "none")
    line = assert_one_line_error(done, "penetration_rate", "1.5")
    assert line == "error: penetration_rate must be in [0, 1], got 1.5"
    assert not out.exists() and not list(tmp_path.iterdir())


def test_the_debug_switch_shows_the_traceback(tmp_path):
    out = tmp_path / "run"
    done = run_recipe("saint_acc", "--penetration-rate", "1.5", "--out-dir", str(out), debug=True)
    assert done.returncode == 1
    assert "Traceback (most recent call last)" in done.stderr
    assert done.stderr.rstrip().endswith("ValueError: penetration_rate must be in [0, 1], got 1.5")
    assert not out.exists()


def test_a_budget_of_part_of_a_batch_names_the_valid_budgets(tmp_path):
    out = tmp_path / "ppo"
    done = run_recipe("saint_ppo", "--total-frames", "600", "--out-dir", str(out))
    assert_one_line_error(done, "total_frames", "frames_per_batch=840", "got 600", "use 840")
    assert not out.exists()
    # train_seeds checks every training's config before any starts (and before torch loads)
    done = run_recipe("train_seeds", "--total-frames", "605", "--runs-dir", str(tmp_path / "seeds"))
    assert_one_line_error(done, "total_frames", "use 600 or 610")
    assert not (tmp_path / "seeds").exists()


def test_a_recipes_own_checks_are_one_line_too(tmp_path):
    done = run_recipe("ttc_readings", "--readings", "bogus", "--out-dir", str(tmp_path / "out"))
    assert_one_line_error(done, "readings", "'bogus'")
    assert not (tmp_path / "out").exists()
    missing = tmp_path / "no-sweep"
    done = run_recipe("report", "--results", str(missing), "--markdown", str(tmp_path / "claims.md"))
    assert_one_line_error(done, str(missing / "run_info.json"), "--runs")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "args, names",
    [
        (("--merge-inflows", "0", "200", "-5", "1800"), ("merge_inflow", "-5")),
        (("--scenario", "offramp", "--exit-inflows", "400", "9000"), ("exit_inflow", "9000")),
        (("--heavy-inflow", "2000"), ("heavy_inflow=2000", "merge_inflows")),
        (("--seeds", "0"), ("seeds", ">= 1")),
    ],
)
def test_the_calibration_checks_every_inflow_before_the_first_episode(tmp_path, args, names):
    """Before the worker pool starts: a bad inflow fails in the parent, not one episode into the sweep."""
    done = run_recipe("calibrate_base", *args, "--out-dir", str(tmp_path / "out"))
    assert_one_line_error(done, *names)
    assert not (tmp_path / "out").exists()


def test_a_good_run_still_trains_into_its_folder(tmp_path):
    """The folder is made after the checks and before the run's first file (its manifest, its checkpoint)."""
    out = tmp_path / "run"
    args = ("--total-frames", "10", "--episode-length", "10", "--warmup-frames", "8", "--logger", "none")
    done = run_recipe("saint_acc", *args, "--out-dir", str(out))
    assert done.returncode == 0, done.stderr
    assert "trained saint for 10 frames (1 episodes, acc 10, ttc 10 gradient steps) in" in done.stdout
    assert (out / "summary.json").is_file() and (out / "policy.pt").is_file()


def test_tyros_own_errors_are_left_to_tyro():
    done = run_recipe("saint_acc", "--penetration-rate", "lots")
    assert done.returncode == 2 and "Traceback" not in done.stderr and "penetration-rate" in done.stderr


@pytest.mark.parametrize(
    "config, message",
    [
        (TrainConfig(total_frames=605), "a multiple of frames_per_batch=10), got 605: use 600 or 610"),
        (TrainConfig(total_frames=7), "a multiple of frames_per_batch=10), got 7: use 10"),
        (TrainConfig(total_frames=90, frames_per_batch=20, workers=2), "got 90: use 80 or 100"),
        (PPOConfig(total_frames=600), "a multiple of frames_per_batch=840), got 600: use 840"),
    ],
)
def test_the_budget_is_whole_batches(config, message):
    with pytest.raises(ValueError, match=r"^total_frames must be a whole number of batches") as error:
        config.validate()
    assert str(error.value).endswith(message)


@pytest.mark.parametrize("config", [TrainConfig(total_frames=600), PPOConfig(total_frames=1680), TrainConfig()])
def test_whole_batches_are_a_valid_budget(config):
    config.validate()


def test_a_resume_without_a_checkpoint_makes_no_folder(tmp_path):
    from saint_torchrl.method import train

    out = tmp_path / "typo"
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(
            TrainConfig(out_dir=str(out), resume=True, total_frames=20, warmup_frames=16, logger="none", progress=False)
        )
    assert not out.exists()


def test_the_packages_bad_input_exits_2_with_one_line(capsys):
    with pytest.raises(BadInputExit) as done, recipe():
        held_threshold("bogus")
    assert done.value.code == 2
    methods = "('saint', 'zhu', 'ablation_trained', 'saint_drac')"
    assert capsys.readouterr().err == f"error: method must be one of {methods}, got 'bogus'\n"


def test_a_missing_file_the_package_checks_for_exits_2(tmp_path, capsys):
    from saint_torchrl.method.policy_file import load_checkpoint

    with pytest.raises(BadInputExit), recipe():
        load_checkpoint(tmp_path / "absent.pt")
    assert capsys.readouterr().err == f"error: no checkpoint at {tmp_path / 'absent.pt'}: nothing to resume\n"


def test_bugs_keep_their_traceback(tmp_path, capsys):
    """Other exceptions, and a ValueError raised inside another library, are not bad inputs."""
    with pytest.raises(TypeError), recipe():
        raise TypeError("a bug")
    with pytest.raises(KeyError), recipe():
        {}["wiring"]  # noqa: B018
    with pytest.raises(ValueError, match="reshape"), recipe():
        np.zeros(3).reshape(2)
    with pytest.raises(FileNotFoundError), recipe():
        (tmp_path / "not-made" / "manifest.json").write_text("{}")  # inside pathlib: a folder nobody made
    assert capsys.readouterr().err == ""


def test_debug_lets_a_bad_input_raise(monkeypatch):
    monkeypatch.setenv(DEBUG_VARIABLE, "1")
    with pytest.raises(ValueError, match="method must be one of"), recipe():
        held_threshold("bogus")


def int_of(text: str) -> int:
    return int(text)


def test_a_worker_processes_error_counts_by_where_the_worker_raised_it(capsys):
    """A pool re-raises a worker's exception with the worker's traceback as text: its last frame decides."""
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as pool:
        with pytest.raises(BadInputExit), recipe():
            pool.submit(held_threshold, "bogus").result()  # raised by the package in the worker
        assert capsys.readouterr().err.startswith("error: method must be one of")
        with pytest.raises(ValueError, match="invalid literal"), recipe():
            pool.submit(int_of, "x").result()  # raised by int() inside this test file: not the package


def test_logs_go_above_the_bars_and_torchrl_stays_quiet():
    code = (
        "import logging\n"
        "from saint_torchrl.cli import recipe\n"
        "with recipe(logging.INFO):\n"
        "    import torchrl\n"
        "    print(type(logging.root.handlers[0]).__name__, logging.getLogger('torchrl').getEffectiveLevel())\n"
    )
    env = {key: value for key, value in os.environ.items() if key not in (DEBUG_VARIABLE, "RL_LOGGING_LEVEL")}
    quiet = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert quiet.stdout.split() == ["_TqdmLoggingHandler", str(logging.WARNING)]
    env[DEBUG_VARIABLE] = "1"
    loud = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert loud.stdout.split() == ["_TqdmLoggingHandler", str(logging.INFO)]


def main_block(path: Path) -> ast.If:
    tree = ast.parse(path.read_text())
    return next(
        node for node in tree.body if isinstance(node, ast.If) and ast.unparse(node.test) == "__name__ == '__main__'"
    )


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_recipe_runs_inside_the_entry_point(path):
    """The whole ``__main__`` block, the command line included, is one ``with recipe(...)``."""
    body = main_block(path).body
    assert len(body) == 1 and isinstance(body[0], ast.With), path.name
    (item,) = body[0].items
    assert isinstance(item.context_expr, ast.Call) and ast.unparse(item.context_expr.func) == "recipe", path.name
    assert "tyro.cli(" in ast.unparse(body[0])
