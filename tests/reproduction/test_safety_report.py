"""The at-speed safety report on crafted runs (no SUMO): tables, the comparison's verdicts, the figure."""

from __future__ import annotations

import pytest

from saint_torchrl.reproduction import safety_at_speed
from saint_torchrl.reproduction.markdown_blocks import read_block, replace_block, write_block


def runs(method, tit, drac, x, checkpoint="a"):
    return [
        {
            "seed": seed,
            "method": method,
            "checkpoint": f"{method}-{checkpoint}{seed % 2}",
            "tit_at_speed": t,
            "drac_events_at_speed": d,
        }
        for seed, (t, d) in enumerate(zip(tit, drac))
    ]


@pytest.fixture
def points():
    return {
        (0.2, "zhu"): runs("zhu", [10, 12, 11, 9, 10, 12, 11, 10], [0] * 8, 0.2),
        (0.2, "saint"): runs("saint", [5, 6, 5, 4, 6, 5, 5, 6], [0, 1, 2, 1, 1, 2, 1, 1], 0.2),
        (0.8, "zhu"): runs("zhu", [10, 11, 10, 12, 9, 10, 11, 12], [0] * 8, 0.8),
        (0.8, "saint"): runs("saint", [10, 12, 9, 11, 10, 11, 12, 10], [0] * 8, 0.8),
    }


def test_the_comparison_finds_where_a_method_is_safer_and_where_it_is_not(points):
    found = {(c.metric, c.x): c for c in safety_at_speed.comparison(points, "saint", "zhu")}
    assert found["tit_at_speed", 0.2].safer and found["tit_at_speed", 0.2].result["unit"] == "%"
    assert found["tit_at_speed", 0.2].result["ours"] == pytest.approx(100 * (85 - 42) / 85)
    assert not found["tit_at_speed", 0.8].safer and not found["tit_at_speed", 0.8].less_safe
    # Zhu has no DRAC events at all: the per-run difference, SAINT-ACC's 1.125 more, is less safe
    drac = found["drac_events_at_speed", 0.2]
    assert drac.result["unit"] != "%" and drac.result["ours"] == pytest.approx(-1.125) and drac.less_safe
    assert found["drac_events_at_speed", 0.8].result["ours"] == 0.0 and not found["drac_events_at_speed", 0.8].safer
    assert [(c.metric, c.x) for c in safety_at_speed.safer_somewhere(list(found.values()))] == [("tit_at_speed", 0.2)]
    table = safety_at_speed.comparison_table(list(found.values()))
    assert "**safer**" in table and "**less safe**" in table and "nan" not in table


def test_the_measures_table_leaves_out_what_the_runs_lack(points):
    table = safety_at_speed.measures_table(points, ["zhu", "saint"])
    assert "TIT at speed (s²) | 0.2 | 10.62 [" in table and "DRAC > 3 m/s² at speed" in table
    assert "PET" not in table  # no run has it


def test_the_figure_is_written(points, tmp_path):
    path = safety_at_speed.plot_distributions(points, ["zhu", "saint"], [0.2, 0.8], tmp_path / "f" / "safety.png")
    assert path.is_file() and path.stat().st_size > 5000


def test_blocks_are_replaced_in_place_and_a_missing_one_is_named(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("intro\n<!-- t:begin -->\nold\n<!-- t:end -->\noutro\n")
    write_block(page, "t", "| a |\n| b |")
    assert page.read_text() == "intro\n<!-- t:begin -->\n| a |\n| b |\n<!-- t:end -->\noutro\n"
    assert read_block(page.read_text(), "t") == "| a |\n| b |"
    with pytest.raises(ValueError, match=r"page.md has no <!-- other:begin --> \.\.\. <!-- other:end --> block"):
        replace_block(page.read_text(), "other", "x", page)


def test_the_speed_shares_say_what_each_measure_sees():
    def row(seed, total, fast):
        return {
            "seed": seed,
            "checkpoint": "a",
            "tit": total,
            "tit_at_speed": fast,
            "pet_conflicts": 0.0,
            "pet_conflicts_at_speed": 0.0,
        }

    points = {(0.0, "base"): [row(0, 100.0, 1.0), row(1, 300.0, 3.0)]}
    table = safety_at_speed.speed_shares(points, [(0.0, "base")])
    assert "| TIT | 1.0 % of 200 |" in table and "| PET < 2 s | — (none) |" in table
