"""The habits that keep the layout: layers, recipes and studies on the installed package, configs with help."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*ROOT.glob("recipes/*.py"), *ROOT.glob("studies/*.py"), *ROOT.glob("benchmarks/*.py")])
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
    # in its own process: import-linter configures logging and would disable the loggers that exist
    # here, so that later tests' caplog would see nothing
    linter = Path(sys.executable).with_name("lint-imports")
    result = subprocess.run(
        [str(linter), "--config", str(ROOT / "pyproject.toml"), "--no-cache"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout[-3000:]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_scripts_use_only_the_installed_package(script):
    source = script.read_text()
    assert "sys.path" not in source, "recipes, studies and benchmarks import the installed package, not a checkout"
    siblings = {p.stem for p in SCRIPTS}
    assert not imported_modules(script) & siblings, "a recipe, study or benchmark imports another one"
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
        "saint_torchrl.method.lagrangian:PPOLagrangianConfig",
        "saint_torchrl.method.cost:CostSettings",
        "saint_torchrl.reproduction.plan:SweepPlan",
    ],
)
def test_library_configs_explain_every_field(config):
    module_name, class_name = config.split(":")
    cls = getattr(importlib.import_module(module_name), class_name)
    assert not fields_without_help(inspect.getsource(sys.modules[cls.__module__]), class_name)  # where it is written


# The one exception: the recipes' entry point prints their error line and routes their logs
# around their bars (tqdm.contrib.logging), drawing none itself; only recipes enter it.
ENTRY_POINT = ROOT / "saint_torchrl" / "cli.py"


def test_the_library_prints_nothing_and_draws_no_bars():
    for path in LIBRARY:
        tree = ast.parse(path.read_text())
        calls = [
            node.func.id for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        ]
        allowed = {"tqdm.contrib.logging"} if path == ENTRY_POINT else set()
        assert path == ENTRY_POINT or "print" not in calls, f"{path} prints (the library logs)"
        assert not {m for m in imported_modules(path) - allowed if m.split(".")[0] in ("tqdm", "tyro")}, path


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


# What a recipe's --help must not load: it parses a config dataclass and prints, nothing more.
HEAVY = ("torch", "tensordict", "torchrl", "ray", "matplotlib", "wandb")
RECIPES = sorted([*ROOT.glob("recipes/*.py"), *ROOT.glob("studies/*.py")])
PACKAGES = ("saint_torchrl", "saint_torchrl.environment", "saint_torchrl.method", "saint_torchrl.reproduction")


def modules_loaded_by(code: str, *args: str) -> list[str]:
    """The HEAVY modules a fresh interpreter holds after running ``code`` (a test of imports, not of time)."""
    report = f"\nimport sys; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code + report, *args], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout
    return ast.literal_eval(out.strip().splitlines()[-1])


@pytest.mark.parametrize("recipe", RECIPES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_recipes_help_loads_no_torch(recipe):
    """``--help`` imports the config's torch-free modules only (torch alone takes seconds to import)."""
    code = (
        "import runpy, sys\n"
        "sys.argv = [sys.argv[1], '--help']\n"
        "try:\n"
        "    runpy.run_path(sys.argv[0], run_name='__main__')\n"
        "except SystemExit as done:\n"
        "    assert done.code == 0, done.code"
    )
    assert modules_loaded_by(code, str(recipe)) == []


def test_importing_the_package_and_the_configs_loads_no_torch():
    code = (
        f"import {', '.join(PACKAGES)}, saint_torchrl.method.training_configs, saint_torchrl.reproduction.sweep_plan\n"
        "import gymnasium\n"
        "assert gymnasium.spec('saint_torchrl/OnRamp-v0').kwargs == {'scenario': 'onramp'}  # registered all the same"
    )
    assert modules_loaded_by(code) == []


def type_checking_imports(module) -> dict[str, str]:
    """name -> module of the ``if TYPE_CHECKING:`` imports of a package's ``__init__``."""
    tree = ast.parse(inspect.getsource(module))
    blocks = [node for node in tree.body if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"]
    return {
        alias.asname or alias.name: node.module
        for block in blocks
        for node in block.body
        if isinstance(node, ast.ImportFrom) and node.module
        for alias in node.names
    }


@pytest.mark.parametrize("package", PACKAGES)
def test_lazy_packages_export_what_they_declare(package):
    """Each package's names resolve on first use to the objects of the modules it says (PEP 562)."""
    module = importlib.import_module(package)
    exports = module._EXPORTS
    assert sorted(exports) == sorted(module.__all__)
    assert type_checking_imports(module) == exports  # what type checkers see is what runs
    for name, source in exports.items():
        assert getattr(module, name) is getattr(importlib.import_module(source), name), name
    assert set(module.__all__) <= set(dir(module))
    with pytest.raises(AttributeError):
        module.not_a_name  # noqa: B018


@pytest.mark.parametrize(
    "old, new",
    [
        ("saint_torchrl.method.trainer:TrainConfig", "saint_torchrl.method.training_configs:TrainConfig"),
        ("saint_torchrl.method.runs:RunConfig", "saint_torchrl.method.training_configs:RunConfig"),
        ("saint_torchrl.method.runs:COLLECTOR_BACKENDS", "saint_torchrl.method.training_configs:COLLECTOR_BACKENDS"),
        (
            "saint_torchrl.method.runs:SETTINGS_BEFORE_THEY_EXISTED",
            "saint_torchrl.method.training_configs:SETTINGS_BEFORE_THEY_EXISTED",
        ),
        ("saint_torchrl.method.training:AgentSettings", "saint_torchrl.method.training_configs:AgentSettings"),
        ("saint_torchrl.method.training:METHODS", "saint_torchrl.method.training_configs:METHODS"),
        ("saint_torchrl.method.training:TTC_PERIOD", "saint_torchrl.method.training_configs:TTC_PERIOD"),
        ("saint_torchrl.method.ppo:PPOConfig", "saint_torchrl.method.training_configs:PPOConfig"),
        ("saint_torchrl.method.ppo:PPOSettings", "saint_torchrl.method.training_configs:PPOSettings"),
        ("saint_torchrl.method.rewards:PAPER_ALPHA", "saint_torchrl.method.training_configs:PAPER_ALPHA"),
        ("saint_torchrl.method.rewards:PAPER_BETA", "saint_torchrl.method.training_configs:PAPER_BETA"),
        ("saint_torchrl.method.rewards:ZHU_TTC_THRESHOLD", "saint_torchrl.method.training_configs:ZHU_TTC_THRESHOLD"),
        (
            "saint_torchrl.method.rewards:DEFAULT_TTC_READING",
            "saint_torchrl.method.training_configs:DEFAULT_TTC_READING",
        ),
        ("saint_torchrl.method.rewards:LEGACY_TTC_READING", "saint_torchrl.method.training_configs:LEGACY_TTC_READING"),
        (
            "saint_torchrl.method.rewards:EFFICIENCY_READINGS",
            "saint_torchrl.method.training_configs:EFFICIENCY_READINGS",
        ),
        ("saint_torchrl.method.rewards:DEFAULT_EFFICIENCY", "saint_torchrl.method.training_configs:DEFAULT_EFFICIENCY"),
        ("saint_torchrl.method.ttc_reward_readings:READINGS", "saint_torchrl.method.training_configs:READINGS"),
        (
            "saint_torchrl.method.ttc_reward_readings:check_reading",
            "saint_torchrl.method.training_configs:check_reading",
        ),
        ("saint_torchrl.method.gymnasium_view:GYM_IDS", "saint_torchrl.method.gymnasium_registry:GYM_IDS"),
        (
            "saint_torchrl.method.gymnasium_view:register_gymnasium_envs",
            "saint_torchrl.method.gymnasium_registry:register_gymnasium_envs",
        ),
        ("saint_torchrl.reproduction.plan:SweepPlan", "saint_torchrl.reproduction.sweep_plan:SweepPlan"),
        (
            "saint_torchrl.reproduction.evaluation:EVALUATION_METHODS",
            "saint_torchrl.reproduction.sweep_plan:EVALUATION_METHODS",
        ),
        *(
            (f"saint_torchrl.reproduction.experiments:{name}", f"saint_torchrl.reproduction.sweep_plan:{name}")
            for name in (
                "EXPERIMENT_NAMES",
                "OPTIONAL_EXPERIMENTS",
                "PENETRATION_RATES",
                "MERGE_INFLOWS",
                "EXIT_INFLOWS",
                "ENTRY_INFLOWS",
                "DECISION_INTERVALS",
                "TTC_THRESHOLDS",
            )
        ),
    ],
    ids=lambda pair: pair,
)
def test_the_settings_are_still_importable_from_their_old_homes(old, new):
    """Written once in a torch-free module; every earlier import keeps working and names the same object."""
    (old_module, name), (new_module, new_name) = old.split(":"), new.split(":")
    assert getattr(importlib.import_module(old_module), name) is getattr(importlib.import_module(new_module), new_name)
