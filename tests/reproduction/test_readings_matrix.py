"""The readings x claims matrix: its readings come from what each sweep ran, and REPRODUCTION.md's is regenerated."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from saint_torchrl.reproduction.readings_matrix import MATRIX_CLAIMS, readings_matrix, sweep_readings

ROOT = Path(__file__).resolve().parents[2]


def _block(document: str, name: str) -> str:
    return document.split(f"<!-- {name}:begin -->\n", 1)[1].split(f"\n<!-- {name}:end -->", 1)[0]


def test_matrix_claims_are_the_central_ones():
    texts = {number: claim.text for number, claim in MATRIX_CLAIMS}
    assert all("on-ramp safety gain over Zhu" in texts[n] for n in range(1, 7))
    assert texts[19].startswith("merging: safety gain over Zhu")
    assert all("trained without the TTC agent" in texts[n] for n in (33, 34))


def test_readings_come_from_the_sweep_and_its_agents():
    first = sweep_readings(ROOT / "docs" / "reproduction")  # the first report: v1 drivers, literal reading
    assert (first.driver, first.ttc_reading, first.efficiency, first.acc_vehicle) == (
        "v1",
        "instantaneous",
        "mainline_speed",
        "sumo-default",
    )
    assert first.agents == "trained" and not first.severity and first.zhu_collision_penalty == 0.0


def test_the_committed_matrix_is_what_its_sweeps_give():
    """REPRODUCTION.md's matrix block regenerates from the committed sweeps its rows name (no new runs)."""
    document = (ROOT / "REPRODUCTION.md").read_text()
    if "<!-- matrix:begin -->" not in document:
        pytest.fail("REPRODUCTION.md has no matrix block (python recipes/report.py --matrix ...)")
    committed = _block(document, "matrix")
    sweeps = list(dict.fromkeys(re.findall(r"^\| `([^`]+)` \|", committed, flags=re.M)))
    assert len(sweeps) >= 3
    assert readings_matrix([ROOT / sweep for sweep in sweeps]).replace(f"{ROOT.as_posix()}/", "") == committed
