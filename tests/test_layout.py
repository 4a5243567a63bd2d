"""The habits that keep the layout: layers, recipes on the installed package, configs with help."""

from __future__ import annotations

import ast
import inspect
import os
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*ROOT.glob("recipes/*.py"), *ROOT.glob("benchmarks/*.py")])
LIBRARY = sorted((ROOT / "saint_torchrl").rglob("*.py"))


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_the_layers_hold():
    from importlinter.cli import lint_imports

    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True, no_logo=True) == 0


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_scripts_use_only_the_installed_package(script):
    source = script.read_text()
    assert "sys.path" not in source, "recipes and benchmarks import the installed package, not a checkout"
    siblings = {p.stem for p in SCRIPTS}
    assert not imported_modules(script) & siblings, "a recipe or benchmark imports another one"
    private = [m for m in imported_modules(script) if m.startswith("saint_torchrl") and "._" in m]
    assert not private


def fields_without_help(source: str, class_name: str) -> list[str]:
    """Fields of a dataclass ``class_name`` in ``source`` with no comment on their line (tyro's help)."""
    lines = source.splitlines()
    classes = [
        node for node in ast.walk(ast.parse(source)) if isinstance(node, ast.ClassDef) and node.name == class_name
    ]
    return [
        field.target.id
        for node in classes
        for field in node.body
        if isinstance(field, ast.AnnAssign)
        and isinstance(field.target, ast.Name)
        and "#" not in lines[field.lineno - 1]
    ]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_script_explains_every_flag(script, monkeypatch, capsys):
    """``--help`` works, and each field of the script's own config has help text."""
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(script), run_name="__main__")
    assert exit_info.value.code == 0
    assert "--help" in capsys.readouterr().out
    source = script.read_text()
    assert "tyro.cli(" in source, "every script's command line comes from its config dataclass"
    assert not fields_without_help(source, "Config")


@pytest.mark.parametrize(
    "config",
    [
        "saint_torchrl.method.trainer:TrainConfig",
        "saint_torchrl.method.training:AgentSettings",
        "saint_torchrl.method.ppo:PPOConfig",
        "saint_torchrl.method.ppo:PPOSettings",
        "saint_torchrl.reproduction.plan:SweepPlan",
    ],
)
def test_library_configs_explain_every_field(config):
    module_name, class_name = config.split(":")
    module = __import__(module_name, fromlist=[class_name])
    assert not fields_without_help(inspect.getsource(module), class_name)


def test_the_library_prints_nothing_and_draws_no_bars():
    for path in LIBRARY:
        tree = ast.parse(path.read_text())
        calls = [
            node.func.id for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        ]
        assert "print" not in calls, f"{path} prints (the library logs)"
        assert not {m for m in imported_modules(path) if m.split(".")[0] in ("tqdm", "tyro")}, path


def test_importing_the_package_changes_no_matplotlib_backend():
    code = (
        "import saint_torchrl, saint_torchrl.reproduction, saint_torchrl.reproduction.figures, matplotlib; "
        "print(matplotlib.get_backend())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "MPLBACKEND": "svg"},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.strip().lower() == "svg"
