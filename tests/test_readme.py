"""The tested examples of the README and of every page under ``docs/`` run as written.

A tested example is a ```python block right after a ``<!-- tested -->`` line; each runs in
its own process, like a user's script.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]


def examples_of(page: Path) -> list[str]:
    return re.findall(r"<!-- tested -->\n```python\n(.*?)```", page.read_text(), flags=re.S)


def page_name(page: Path) -> str:
    """``README``, ``guide/torchrl``, ``calibration``: the page's path under docs/, no suffix."""
    return "README" if page == README else page.relative_to(ROOT / "docs").with_suffix("").as_posix()


# (test id, code): README-1, README-2, ..., guide/getting_started-1, ...
EXAMPLES = [(f"{page_name(page)}-{i}", code) for page in PAGES for i, code in enumerate(examples_of(page), 1)]
BLOCKS = [code for _, code in EXAMPLES]


def test_the_docs_have_tested_examples():
    """The README shows at least one tested example, and the pages together the TorchRL and Gymnasium ones."""
    assert examples_of(README)
    assert examples_of(ROOT / "docs" / "evaluate_your_agent.md")  # one's own agent, from Python
    assert len(BLOCKS) >= 7
    assert len({name for name, _ in EXAMPLES}) == len(EXAMPLES)


@pytest.mark.parametrize("code", BLOCKS, ids=[name for name, _ in EXAMPLES])
def test_readme_example_runs(code, tmp_path):
    script = tmp_path / "example.py"
    # a guard, as a user's script with worker processes needs one
    body = "\n".join("    " + line for line in code.splitlines())
    script.write_text(f"def main():\n{body}\n\n\nif __name__ == '__main__':\n    main()\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
