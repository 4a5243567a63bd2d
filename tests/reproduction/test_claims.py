"""The claims engine on crafted results: verdicts and claim arithmetic (no SUMO)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from saint_torchrl.reproduction.claims import (
    ABSOLUTE,
    AT_SPEED_SAFETY,
    CLAIMS,
    SAFETY_READINGS,
    TIT_AT_SPEED,
    TIT_SAFETY,
    Claim,
    evaluate_claim,
    judge,
    on_metric,
    verdict,
)
from saint_torchrl.reproduction.claims_report import _cell
from saint_torchrl.reproduction.verdicts import Verdict, VerdictClass


def test_verdicts():
    claim = Claim("x", "penetration_on", "near_collision_events", "at", 40.0, x=0.8)
    result = {"ours": 50.0, "n": 20}
    assert verdict(claim, {**result, "low": 30.0, "high": 60.0}) == "reproduced"
    assert verdict(claim, {**result, "low": -5.0, "high": 60.0}).startswith("inconclusive")
    assert verdict(claim, {**result, "low": 45.0, "high": 60.0}) == "partly (direction; ours larger)"
    assert verdict(claim, {**result, "low": -5.0, "high": 20.0}).startswith("not reproduced")
    assert verdict(claim, {**result, "low": -50.0, "high": -20.0}) == "contradicted"
    assert verdict(claim, {**result, "low": math.nan, "high": math.nan}).startswith("undefined")
    assert verdict(claim, {**result, "n": 3, "low": 30.0, "high": 60.0}).startswith("too few")
    assert verdict(claim, {"ours": None}) == "no runs"
    marginal = Claim("m", "interval", "mean_speed", "direction", x=1.0, x_other=3.0, sign=0)
    assert verdict(marginal, {**result, "low": -0.5, "high": 0.5}) == "reproduced"
    assert verdict(marginal, {**result, "low": -0.5, "high": 1.5}) == "inconclusive"
    assert verdict(marginal, {**result, "low": 1.2, "high": 1.5}) == "not reproduced"


def test_claims_on_paired_rows():
    def rows(method, values):
        return [
            {"seed": i, "near_collision_events": v, "mean_speed": 20.0 + v, "method": method}
            for i, v in enumerate(values)
        ]

    points = {
        (0.4, "saint"): rows("saint", [5, 5, 5, 5, 5]),
        (0.4, "zhu"): rows("zhu", [10, 10, 10, 10, 10]),
        (0.8, "saint"): rows("saint", [0, 0, 0, 0, 0]),
        (0.8, "zhu"): rows("zhu", [0, 0, 0, 0, 0]),
    }
    up_to = evaluate_claim(Claim("u", "e", "near_collision_events", "max", 50.0), points)
    assert up_to["ours"] == pytest.approx(50.0) and up_to["where"] == 0.4  # 0.8 has no relative gain
    mean = evaluate_claim(Claim("m", "e", "near_collision_events", "mean", 50.0), points)
    # one point has no relative gain: the average is of the per-run differences, (5 + 0) / 2 fewer events
    assert mean["unit"] == ABSOLUTE and mean["ours"] == pytest.approx(2.5) and mean["low"] == mean["high"] == 2.5
    assert evaluate_claim(Claim("n", "e", "mean_speed", "mean", 1.0), {})["ours"] is None


def absolute_points(saint, zhu, x=0.2):
    def rows(method, values):
        return [{"seed": i, "near_collision_events_at_speed": v, "method": method} for i, v in enumerate(values)]

    return {(x, "saint"): rows("saint", saint), (x, "zhu"): rows("zhu", zhu)}


@pytest.mark.parametrize(
    "saint, zhu, paper, difference, kind",
    [
        ([0] * 8, [0] * 8, 7.1, 0.0, VerdictClass.NOT_REPRODUCED),  # none on either side
        ([0] * 8, [0, 0, 0, 0, 0, 0, 0, 1], 7.1, 0.125, VerdictClass.INCONCLUSIVE),  # Zhu's mean 0 in many resamples
        ([1, 2, 1, 1, 2, 1, 3, 1], [0] * 8, 7.1, -1.5, VerdictClass.CONTRADICTED),  # SAINT-ACC worse, claimed better
        ([1, 2, 1, 1, 2, 1, 3, 1], [0] * 8, -7.1, -1.5, VerdictClass.PARTLY),  # claimed worse: the direction holds
    ],
)
def test_an_undefined_gain_is_an_absolute_difference_with_a_verdict_on_it(saint, zhu, paper, difference, kind):
    claim = Claim("c", "penetration_on", "near_collision_events_at_speed", "at", paper, x=0.2)
    result = evaluate_claim(claim, absolute_points(saint, zhu))
    assert result["unit"] == ABSOLUTE and result["ours"] == pytest.approx(difference)  # positive: fewer with SAINT
    assert math.isfinite(result["low"]) and math.isfinite(result["high"]) and result["low"] <= result["high"]
    judged = judge(claim, result)
    assert judged.kind is kind and Verdict.parse(judged.text) == judged
    cell = _cell(result)[0]
    assert "nan" not in cell and cell.endswith(ABSOLUTE)


def test_a_relative_gain_stays_relative_where_the_reference_has_events():
    claim = Claim("c", "penetration_on", "near_collision_events_at_speed", "at", 7.1, x=0.2)
    result = evaluate_claim(claim, absolute_points([4, 5, 6, 5, 4, 5, 6, 5], [10] * 8))
    assert result["unit"] == "%" and result["ours"] == pytest.approx(50.0)


def test_every_safety_claim_has_each_reading_and_only_they():
    safety = [number for number, claim in enumerate(CLAIMS, 1) if on_metric(claim, TIT_SAFETY) is not None]
    # the safety claims, and the motivation sweep's direction claim on the same count
    assert safety == [1, 2, 3, 4, 5, 6, 7, 13, 14, 18, 19, 21, 22, 30, 34]
    assert set(SAFETY_READINGS) == {AT_SPEED_SAFETY, TIT_SAFETY, TIT_AT_SPEED}


def _block(document: str, name: str) -> str:
    return document.split(f"<!-- {name}:begin -->\n", 1)[1].split(f"\n<!-- {name}:end -->", 1)[0]


# REPRODUCTION.md's claims blocks and the committed sweeps they come from
COMMITTED_SWEEPS = {
    "claims-at-speed": "docs/reproduction-at-speed",
    "claims-fidelity": "docs/reproduction-fidelity",
    "claims": "docs/reproduction-paper-regime",
    "claims-instantaneous": "docs/reproduction-paper-regime-instantaneous",
    "claims-v1": "docs/reproduction",
}


@pytest.mark.parametrize("block", sorted(COMMITTED_SWEEPS))
def test_the_committed_sweeps_regenerate_their_claims_tables(block):
    """Each claims block of REPRODUCTION.md is what its committed results give (no new runs)."""
    import json
    from pathlib import Path

    from saint_torchrl.reproduction import SweepPlan
    from saint_torchrl.reproduction.claims_report import claims_plan, claims_table

    root = Path(__file__).resolve().parents[2]
    results = root / COMMITTED_SWEEPS[block]
    plan = claims_plan(SweepPlan.from_dict(json.loads((results / "run_info.json").read_text())["config"]))
    assert claims_table(plan, results) == _block((root / "REPRODUCTION.md").read_text(), block)


def test_verdict_classes_and_their_tally():
    from saint_torchrl.reproduction.claims import CLAIMS
    from saint_torchrl.reproduction.claims_report import verdict_changes
    from saint_torchrl.reproduction.verdicts import Verdict, VerdictClass

    assert Verdict.parse("partly (direction; ours smaller)") == Verdict(VerdictClass.PARTLY, "ours smaller")
    assert (
        Verdict.parse("inconclusive (consistent with the paper and with no effect)").kind is VerdictClass.INCONCLUSIVE
    )
    assert Verdict.parse("not reproduced (no effect found)").kind is VerdictClass.NOT_REPRODUCED
    assert Verdict.parse("reproduced") == Verdict(VerdictClass.REPRODUCED)
    reasons = ("no runs", "no runs (agents not trained)", "too few runs (< 5)")
    assert {Verdict.parse(v).kind for v in reasons} == {VerdictClass.NO_VERDICT}
    before = ["contradicted"] * len(CLAIMS)
    after = ["reproduced", *before[1:]]
    text = verdict_changes(before, after, ("v1", "paper-regime"))
    assert "| reproduced | 0 | 1 |" in text and f"| contradicted | {len(CLAIMS)} | {len(CLAIMS) - 1} |" in text
    assert f"| 1 | {CLAIMS[0].text} | contradicted | reproduced |" in text
    assert "No claim changed class." in verdict_changes(before, before)
    with pytest.raises(ValueError, match="claims"):
        verdict_changes(before, after[:-1])


def _judged_by_class():
    """One crafted (claim, result) per verdict class, and the verdict each must get."""
    from saint_torchrl.reproduction.verdicts import MIN_RUNS, VerdictClass

    claim = Claim("x", "penetration_on", "near_collision_events", "at", 40.0, x=0.8)
    result = {"ours": 50.0, "n": MIN_RUNS}
    return {
        VerdictClass.REPRODUCED: (claim, {**result, "low": 30.0, "high": 60.0}),
        VerdictClass.PARTLY: (claim, {**result, "low": 45.0, "high": 60.0}),
        VerdictClass.INCONCLUSIVE: (claim, {**result, "low": -5.0, "high": 60.0}),
        VerdictClass.NOT_REPRODUCED: (claim, {**result, "low": -5.0, "high": 20.0}),
        VerdictClass.CONTRADICTED: (claim, {**result, "low": -50.0, "high": -20.0}),
        VerdictClass.NO_VERDICT: (claim, {**result, "n": MIN_RUNS - 1, "low": 30.0, "high": 60.0}),
    }


def test_every_verdict_class_is_reachable_and_in_the_rule():
    """Each class is what ``judge`` returns for some result, reads back from its text, and the rule names it."""
    from saint_torchrl.reproduction.claims import judge
    from saint_torchrl.reproduction.verdicts import VERDICT_RULE, Verdict, VerdictClass

    cases = _judged_by_class()
    assert set(cases) == set(VerdictClass)
    for kind, (claim, result) in cases.items():
        judged = judge(claim, result)
        assert judged.kind is kind and str(judged) == judged.text == verdict(claim, result)
        assert Verdict.parse(judged.text) == judged
        assert kind.value in VERDICT_RULE, kind


def test_the_rule_is_written_from_its_constants():
    from saint_torchrl.reproduction import verdicts

    assert verdicts.VERDICT_RULE == verdicts._verdict_rule(verdicts.MIN_RUNS, verdicts.MARGINAL)
    assert f"Fewer than {verdicts.MIN_RUNS} paired runs get no verdict." in verdicts.VERDICT_RULE
    assert f"within ±{verdicts.MARGINAL:g} m/s" in verdicts.VERDICT_RULE
    other = verdicts._verdict_rule(7, 2.5)
    assert "Fewer than 7 paired runs" in other and "within ±2.5 m/s" in other


def test_the_class_survives_rewording():
    """The tally counts a verdict's class, not its sentence: a reworded detail stays in its class."""
    from saint_torchrl.reproduction.claims import CLAIMS
    from saint_torchrl.reproduction.claims_report import verdict_changes
    from saint_torchrl.reproduction.verdicts import Verdict, VerdictClass

    reworded = [Verdict(VerdictClass.INCONCLUSIVE, "a detail no code writes today")] * len(CLAIMS)
    plain = [Verdict(VerdictClass.INCONCLUSIVE)] * len(CLAIMS)
    text = verdict_changes(plain, reworded)
    assert f"| inconclusive | {len(CLAIMS)} | {len(CLAIMS)} |" in text and "No claim changed class." in text
    assert Verdict(VerdictClass.PARTLY, "reworded").text == "partly (direction; reworded)"
    assert Verdict.parse("partly (direction; reworded)").kind is VerdictClass.PARTLY
    # a text no verdict has is refused, not counted as "no verdict"
    for junk in ("reproduced!", "mostly reproduced", "partly (direction)x", "no run", "inconclusive ()", ""):
        with pytest.raises(ValueError, match="not the text of a verdict"):
            Verdict.parse(junk)
    with pytest.raises(ValueError, match="not the text of a verdict"):
        verdict_changes(["reproduced"] * len(CLAIMS), ["reproduced (nearly"] + ["reproduced"] * (len(CLAIMS) - 1))


def test_claims_of_untrained_agents_have_no_runs(tmp_path):
    """A rerun under way (some scenarios' agents not trained yet) still gets its table."""
    import shutil
    from pathlib import Path

    from saint_torchrl.reproduction import SweepPlan
    from saint_torchrl.reproduction.claims import CLAIMS
    from saint_torchrl.reproduction.claims_report import claim_verdicts, claims_plan
    from saint_torchrl.reproduction.verdicts import VerdictClass

    policies = Path(__file__).resolve().parents[2] / "docs" / "results" / "paper-regime-event"
    for agent in ("saint", "zhu"):  # the on-ramp's agents only
        shutil.copy(policies / f"{agent}-onramp-s0-policy.pt", tmp_path)
    (tmp_path / "results.jsonl").write_text("")
    plan = claims_plan(SweepPlan(experiments=("penetration_on",), runs=5, checkpoint_dir=str(tmp_path)))
    judged = claim_verdicts(plan, tmp_path)
    verdicts = {(claim.experiment, claim.versus): verdict for claim, _, verdict in judged}
    assert {verdict.kind for verdict in verdicts.values()} == {VerdictClass.NO_VERDICT}
    not_trained = "no runs (agents not trained)"
    assert str(verdicts["penetration_off", "zhu"]) == str(verdicts["exiting", "base"]) == not_trained
    assert str(verdicts["penetration_on", "zhu"]) == str(verdicts["merging", "zhu"]) == "no runs"
    # the on-ramp's trained ablation is missing: its claims say so, and hide none of the others' runs
    assert str(verdicts["penetration_on", "ablation_trained"]) == not_trained
    assert len(judged) == len(CLAIMS)


# REPRODUCTION.md's tally blocks: (claims block before, claims block after, column labels)
COMMITTED_TALLIES = {
    "tally-fidelity": ("claims", "claims-fidelity", ("before the fidelity work", "now")),
    "tally": ("claims-v1", "claims", ("first report", "now")),
    "tally-instantaneous": ("claims", "claims-instantaneous", ("event (chosen)", "instantaneous (literal)")),
}


def _verdicts(claims_block: str) -> list[str]:
    """The verdict column of a claims table, claim by claim."""
    lines = claims_block.splitlines()
    column = [cell.strip() for cell in lines[0].split("|")].index("verdict")
    rows = [line for line in lines if line.startswith("| ") and line[2].isdigit()]
    return [row.split("|")[column].strip() for row in rows]


@pytest.mark.parametrize("tally", sorted(COMMITTED_TALLIES))
def test_the_committed_tallies_are_their_claims_tables_verdicts(tally):
    """Each tally block is verdict_changes of the two claims blocks it compares (themselves checked above)."""
    from pathlib import Path

    from saint_torchrl.reproduction.claims import CLAIMS
    from saint_torchrl.reproduction.claims_report import verdict_changes

    document = (Path(__file__).resolve().parents[2] / "REPRODUCTION.md").read_text()
    before, after, labels = COMMITTED_TALLIES[tally]
    before_verdicts, after_verdicts = _verdicts(_block(document, before)), _verdicts(_block(document, after))
    assert len(before_verdicts) == len(after_verdicts) == len(CLAIMS)
    assert verdict_changes(before_verdicts, after_verdicts, labels) == _block(document, tally)


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from([kind for kind in VerdictClass if kind is not VerdictClass.NO_VERDICT]), detail=st.text())
def test_every_graded_verdict_reads_back_from_its_text(kind, detail):
    """Whatever its detail (one character, brackets, none), a graded verdict's sentence parses back to it."""
    assert Verdict.parse(Verdict(kind, detail).text) == Verdict(kind, detail)


def test_a_bare_no_verdict_reads_back_without_a_detail():
    from saint_torchrl.reproduction.verdicts import NO_VERDICT_REASONS

    assert Verdict.parse(Verdict(VerdictClass.NO_VERDICT).text) == Verdict(VerdictClass.NO_VERDICT)
    for reason in NO_VERDICT_REASONS:
        assert Verdict.parse(reason) == Verdict(VerdictClass.NO_VERDICT, reason)
