"""Every arrow in the package points one way: the import-linter contract that says so, and that it can fail."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = "every arrow in the package points one way"
LINT_IMPORTS = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"


def contract() -> dict:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    [found] = [c for c in config["contracts"] if c["name"] == CONTRACT]
    return found


def lint(package: str, checked: dict, folder: Path, path: Path) -> tuple[int, str]:
    """``lint-imports`` with the contract ``checked`` alone on ``package`` (found under ``path``): exit code, report.

    In its own process: import-linter's logging setup disables every logger already made.
    """
    lines = [f'[tool.importlinter]\nroot_package = "{package}"\n\n[[tool.importlinter.contracts]]']
    lines += [f"{key} = {json.dumps(value)}" for key, value in checked.items()]
    config = folder / "importlinter.toml"
    config.write_text("\n".join(lines) + "\n")
    done = subprocess.run(
        [LINT_IMPORTS, "--config", str(config), "--no-cache"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(path)},
    )
    return done.returncode, done.stdout + done.stderr


def test_the_package_has_no_import_circles(tmp_path):
    checked = contract()
    assert checked["type"] == "acyclic_siblings" and checked["ancestors"] == ["saint_torchrl"]
    code, report = lint("saint_torchrl", checked, tmp_path, ROOT)
    assert code == 0 and f"{CONTRACT} KEPT" in report, report


def test_the_contract_catches_a_circle_through_an_import_inside_a_function(tmp_path):
    # the shape of the circles it replaced: training -> ppo in a function, ppo -> training at the top
    package = tmp_path / "src" / "circle"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "training.py").write_text("def load():\n    from circle.ppo import build\n    return build()\n")
    (package / "ppo.py").write_text("from circle.training import load\n\ndef build():\n    return load\n")
    checked = {**contract(), "ancestors": ["circle"]}
    checked.pop("ignore_imports", None)
    code, report = lint("circle", checked, tmp_path, tmp_path / "src")
    assert code != 0 and f"{CONTRACT} BROKEN" in report and "No cycles are allowed in circle" in report, report


def test_the_contract_excuses_no_import():
    """No circle is excused: every arrow in the package points one way, annotations included."""
    assert not contract().get("ignore_imports")
