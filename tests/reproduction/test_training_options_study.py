"""studies/training_options.py on a small grid: a real fused-Adam Zhu agent beside the report's Zhu, its blocks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from saint_torchrl.reproduction.markdown_blocks import read_block

ROOT = Path(__file__).resolve().parents[2]
BLOCKS = ("options-measures", "options-versus-zhu")


def run(script: str, *args: str, cwd: Path, status: int = 0) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )
    assert done.returncode == status, done.stderr[-3000:]
    return done


def test_the_study_evaluates_an_option_agent_against_its_method_and_fills_its_blocks(tmp_path):
    run("recipes/zhu.py", "--total-frames", "300", "--fused-adam", "--out-dir", "zhu-s0", "--no-progress", cwd=tmp_path)
    page = tmp_path / "page.md"
    page.write_text("# page\n\n" + "".join(f"<!-- {b}:begin -->\n<!-- {b}:end -->\n" for b in BLOCKS))
    args = ["--agent", f"zhu-fused={tmp_path}/zhu-s{{seed}}/policy.pt", "--methods", "base", "zhu"]
    args += ["--checkpoint-seeds", "0", "--runs", "2", "--penetration-rates", "0.8", "--episode-length", "30"]
    args += ["--out-dir", str(tmp_path / "sweep"), "--markdown", str(page)]
    run("studies/training_options.py", *args, cwd=ROOT)
    rows = [json.loads(line) for line in (tmp_path / "sweep" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 6 and {row["method"] for row in rows} == {"base", "zhu", "zhu-fused"}
    text = page.read_text()
    assert "| zhu-fused |" in read_block(text, "options-measures")
    versus = read_block(text, "options-versus-zhu")
    assert "| zhu-fused | mean speed |" in versus and "Base" not in versus


def test_an_agent_named_for_no_method_is_refused_before_any_run(tmp_path):
    done = run(
        "studies/training_options.py",
        *("--agent", "mine=x.pt", "--out-dir", str(tmp_path / "sweep"), "--markdown", str(tmp_path / "p.md")),
        cwd=ROOT,
        status=2,
    )
    assert "agent names must be <method>-<option>" in done.stderr and "mine" in done.stderr
    assert not (tmp_path / "sweep").exists()
