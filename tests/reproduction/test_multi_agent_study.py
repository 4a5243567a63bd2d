"""studies/multi_agent.py on a small grid: a real IPPO policy evaluated beside Base and SAINT-ACC, blocks and figure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from saint_torchrl.reproduction.markdown_blocks import read_block

ROOT = Path(__file__).resolve().parents[2]
BLOCKS = ("marl-measures", "marl-versus-saint", "marl-versus-mine")


def run(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def test_the_study_evaluates_a_multi_agent_policy_and_fills_its_blocks(tmp_path):
    run("recipes/marl_ppo.py", "--total-frames", "840", "--max-agents", "8", "--out-dir", "ippo-s0", cwd=tmp_path)
    page = tmp_path / "page.md"
    page.write_text("# page\n\n" + "".join(f"<!-- {b}:begin -->\n<!-- {b}:end -->\n" for b in BLOCKS))
    args = [
        "--agent",
        f"mine={tmp_path}/ippo-s{{seed}}/policy.pt",
        "--methods",
        "base",
        "saint",
        "--versus",
        "saint",
        "mine",
    ]
    args += ["--checkpoint-seeds", "0", "--runs", "2", "--penetration-rates", "0.8", "--episode-length", "30"]
    args += ["--out-dir", str(tmp_path / "sweep"), "--markdown", str(page), "--figure", str(tmp_path / "f.png")]
    run("studies/multi_agent.py", *args, cwd=ROOT)
    rows = [json.loads(line) for line in (tmp_path / "sweep" / "results.jsonl").read_text().splitlines()]
    by = {(row["method"], row["seed"]): row for row in rows}
    assert len(rows) == 6 and {method for method, _ in by} == {"base", "saint", "mine"}
    assert by["mine", 10000]["checkpoint_sha"] == by["mine", 10001]["checkpoint_sha"]  # one training seed
    assert all(by["mine", seed]["mean_speed"] > 0 for seed in (10000, 10001))
    # 8 slots at 80 %: some equipped vehicles find none, and the rows say how many; the fleet env has no slots
    assert all(by["mine", seed]["unslotted_total"] > 0 for seed in (10000, 10001))
    assert "unslotted_total" not in by["saint", 10000]
    text = page.read_text()
    assert "near collisions at speed" in read_block(text, "marl-measures")
    versus = read_block(text, "marl-versus-saint")
    assert "| mine | mean speed |" in versus and "| Base" in versus
    assert "| SAINT-ACC | mean speed |" in read_block(text, "marl-versus-mine")
    assert (tmp_path / "f.png").stat().st_size > 10_000
