"""studies/constrained.py on a small grid: the sweep, its three blocks and the figure, from real SUMO runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from saint_torchrl.reproduction.markdown_blocks import read_block
from saint_torchrl.reproduction.sweep_plan import CURRENT_AGENTS

ROOT = Path(__file__).resolve().parents[2]
BLOCKS = ("constrained-measures", "constrained-limits", "constrained-versus")


def test_the_study_fills_its_blocks_and_draws_its_figure(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# page\n\n" + "".join(f"<!-- {b}:begin -->\n<!-- {b}:end -->\n" for b in BLOCKS))
    # the committed SAINT-ACC agents under a name of one's own: its runs must equal saint's, seed for seed
    mine = f"mine={ROOT / CURRENT_AGENTS}/saint-onramp-s{{seed}}-policy.pt"
    args = ["--agent", mine, "--methods", "base", "saint", "--checkpoint-seeds", "0", "1", "--runs", "2"]
    args += ["--penetration-rates", "0.8", "--episode-length", "30", "--cost-limits", "50", "--workers", "2"]
    args += ["--out-dir", str(tmp_path / "sweep"), "--markdown", str(page), "--figure", str(tmp_path / "f.png")]
    done = subprocess.run(
        [sys.executable, str(ROOT / "studies" / "constrained.py"), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [json.loads(line) for line in (tmp_path / "sweep" / "results.jsonl").read_text().splitlines()]
    by = {(row["method"], row["seed"]): row for row in rows}
    assert len(rows) == 6 and all("episode_cost" in row for row in rows)
    for seed in (10000, 10001):
        assert by["mine", seed]["checkpoint_sha"] == by["saint", seed]["checkpoint_sha"]  # run i: seed i mod 2
        assert by["mine", seed]["episode_cost"] == by["saint", seed]["episode_cost"]
    assert by["mine", 10000]["checkpoint_sha"] != by["mine", 10001]["checkpoint_sha"]
    text = page.read_text()
    limits = read_block(text, "constrained-limits")
    within = sum(by["mine", seed]["episode_cost"] <= 50 for seed in (10000, 10001))
    assert f"| mine | 0.8 | {within} of 2 |" in limits
    assert "| mine | mean speed | +0.0 % (n=2, no CI) |" in read_block(text, "constrained-versus")
    assert "episode cost" in read_block(text, "constrained-measures")
    assert (tmp_path / "f.png").stat().st_size > 10_000
