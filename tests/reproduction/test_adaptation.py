"""How much agents adapt: modal shares, mutual information and its permutation null (pure), and the recipe on SUMO."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from saint_torchrl.cli import DEBUG_VARIABLE
from saint_torchrl.reproduction.adaptation import (
    entropy,
    modal_share,
    mutual_information,
    mutual_information_test,
    quantile_states,
)

ROOT = Path(__file__).resolve().parents[2]
labels = st.lists(st.integers(min_value=0, max_value=5), min_size=2, max_size=80)


def test_a_constant_action_has_modal_share_one_and_no_information():
    state = np.random.default_rng(0).integers(0, 9, 300)
    test = mutual_information_test(state, np.full(300, 8), permutations=50)
    assert modal_share(np.full(300, 8)) == (8.0, 1.0)
    assert test.bits == test.plugin_bits == test.action_entropy_bits == test.null_p95_bits == 0.0
    assert test.p_value == 1.0 and test.samples == 300 and test.permutations == 50


def test_the_modal_share_of_a_tie_is_the_smallest_value():
    assert modal_share([5, 1, 5, 1, 3]) == (1.0, 0.4)
    assert modal_share(np.array([2.5, 2.5, 6.0, 2.5])) == (2.5, 0.75)
    with pytest.raises(ValueError, match="actions"):
        modal_share([])


@settings(deadline=None)  # the deadline would time the machine's load, not the code
@given(labels, st.lists(st.integers(min_value=0, max_value=3), min_size=6, max_size=6))
def test_an_action_that_is_a_function_of_the_state_carries_all_its_entropy(state, mapping):
    action = [mapping[s] for s in state]
    assert mutual_information(state, action) == pytest.approx(entropy(action), abs=1e-12)
    assert mutual_information(state, action, corrected=False) == pytest.approx(
        entropy(action, corrected=False), abs=1e-12
    )
    test = mutual_information_test(state, action, permutations=5)
    assert test.bits == pytest.approx(test.action_entropy_bits, abs=1e-12)


@settings(deadline=None)
@given(labels.flatmap(lambda x: st.tuples(st.just(x), st.lists(st.integers(0, 4), min_size=len(x), max_size=len(x)))))
def test_the_plug_in_estimate_is_bounded_symmetric_and_blind_to_relabelling(pair):
    x, y = pair
    plugin = mutual_information(x, y, corrected=False)
    assert -1e-12 <= plugin <= min(entropy(x, corrected=False), entropy(y, corrected=False)) + 1e-12
    assert mutual_information(y, x, corrected=False) == pytest.approx(plugin, abs=1e-12)
    assert mutual_information([10 * v + 3 for v in x], [-v for v in y]) == pytest.approx(mutual_information(x, y))


def test_independent_actions_give_about_zero_and_a_p_value_that_is_not_small():
    plugin, corrected, p_values = [], [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        state, action = rng.integers(0, 27, 1000), rng.integers(0, 5, 1000)
        test = mutual_information_test(state, action, permutations=200, seed=seed)
        plugin.append(test.plugin_bits)
        corrected.append(test.bits)
        p_values.append(test.p_value)
    # under independence p is about uniform: one in 20 below 0.05 is expected, more than 4 would not be
    assert np.median(p_values) > 0.2 and sum(p < 0.05 for p in p_values) <= 4
    # the plug-in estimate is biased upwards ((27 - 1)(5 - 1) / (2 N ln 2) = 0.075 bits); Miller-Madow removes most
    assert np.mean(plugin) > 0.05
    assert abs(np.mean(corrected)) < np.mean(plugin) / 4


def test_the_permutation_null_is_seeded():
    rng = np.random.default_rng(3)
    state, action = rng.integers(0, 6, 400), rng.integers(0, 4, 400)
    first = mutual_information_test(state, action, permutations=100, seed=7)
    assert mutual_information_test(state, action, permutations=100, seed=7) == first
    assert mutual_information_test(state, action, permutations=100, seed=8).null_p95_bits != first.null_p95_bits


def blocky(rng: np.random.Generator, episodes: int, length: int, blocks: int) -> np.ndarray:
    """Labels that hold for ``length // blocks`` decisions at a time: autocorrelated like an agent's choices."""
    return np.repeat(rng.integers(0, 3, (episodes, blocks)), length // blocks, axis=1).reshape(-1)


def test_the_episode_null_keeps_autocorrelated_but_unrelated_sequences_unrelated():
    """An i.i.d. shuffle calls two slowly varying independent sequences related; permuting episodes does not."""
    iid, episodes = [], []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        state, action = blocky(rng, 9, 100, 4), blocky(rng, 9, 100, 4)
        groups = np.repeat(np.arange(9), 100)
        iid.append(mutual_information_test(state, action, permutations=200, seed=seed).p_value)
        episodes.append(mutual_information_test(state, action, groups=groups, permutations=200, seed=seed).p_value)
    assert np.median(iid) < 0.01  # spurious "evidence": 400 decisions carry the information of 36 blocks
    assert np.median(episodes) > 0.1 and min(episodes) > 0.01


def test_an_action_that_moves_with_the_condition_is_found_across_nine_episodes():
    """The recipe's design: 3 conditions x 3 traffic seeds; a TTC* that rises with the inflow, with noise."""
    rng = np.random.default_rng(0)
    condition = np.repeat([400.0, 1200.0, 2000.0], 3 * 420)
    groups = np.repeat(np.arange(9), 420)
    ttc = np.repeat([2, 5, 9], 3 * 420) + rng.integers(0, 2, len(condition))
    test = mutual_information_test(condition, ttc, groups=groups, permutations=500, seed=0)
    assert test.p_value < 0.01 and test.bits > 1.0 > test.null_p95_bits
    # the same actions in episodes that ignore the condition: no evidence
    shuffled = ttc.reshape(9, 420)[[0, 3, 6, 1, 4, 7, 2, 5, 8]].reshape(-1)
    assert mutual_information_test(condition, shuffled, groups=groups, permutations=500).p_value > 0.5


def test_quantile_states_bin_each_feature_and_ignore_the_constant_ones():
    rng = np.random.default_rng(0)
    features = np.column_stack([rng.normal(size=600), rng.exponential(size=600), np.full(600, 0.36)])
    states = quantile_states(features, bins=3)
    assert sorted(set(states.tolist())) == list(range(9))  # 3 x 3 x 1 cells, all occupied
    monotone = features * [2.0, 1.0, 1.0] + [5.0, 0.0, 0.0]
    assert (quantile_states(np.column_stack([monotone[:, 0], np.exp(features[:, 1]), features[:, 2]])) == states).all()
    assert (quantile_states(features, bins=1) == 0).all()
    assert sorted(np.bincount(quantile_states(features[:, :1], bins=3)).tolist()) == [200, 200, 200]


def test_bad_inputs_name_their_parameter():
    with pytest.raises(ValueError, match="same length"):
        mutual_information([0, 1], [0, 1, 1])
    with pytest.raises(ValueError, match="permutations"):
        mutual_information_test([0, 1], [0, 1], permutations=0)
    with pytest.raises(ValueError, match="groups must all hold as many decisions"):
        mutual_information_test([0, 1, 0], [0, 1, 1], groups=[0, 0, 1])
    with pytest.raises(ValueError, match="groups must give one label per decision"):
        mutual_information_test([0, 1, 0], [0, 1, 1], groups=[0, 1])
    with pytest.raises(ValueError, match="bins"):
        quantile_states(np.zeros((3, 2)), bins=0)
    with pytest.raises(ValueError, match="features"):
        quantile_states(np.zeros(3))


def run_recipe(*args: str) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key not in (DEBUG_VARIABLE, "RL_LOGGING_LEVEL")}
    script = ROOT / "recipes" / "policy_actions.py"
    run = [sys.executable, str(script), *args]
    return subprocess.run(run, capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)


def test_a_training_seed_is_not_a_held_out_traffic_seed(tmp_path):
    done = run_recipe("--seeds", "0", "1", "--traffic-seeds", "20000", "1", "--out", str(tmp_path / "a"))
    assert done.returncode == 2 and done.stderr.startswith("error: traffic_seeds"), done.stderr
    assert not list(tmp_path.iterdir())


def test_the_recipe_writes_each_set_and_keeps_the_others(tmp_path):
    """Real SUMO, short episodes: two sets, then one of them again with other settings."""
    out = tmp_path / "adaptation"
    short = ("--seeds", "0", "--episode-length", "4", "--permutations", "20", "--out", str(out))
    done = run_recipe(
        "--methods", "saint", "zhu", "--values", "400", "2000", "--traffic-seeds", "20000", "20001", *short
    )
    assert done.returncode == 0, done.stderr
    with open(out.with_suffix(".csv"), newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["method"], r["condition"], r["decisions"]) for r in rows] == [
        (method, condition, decisions)
        for method in ("saint", "zhu")
        for condition, decisions in (("400", "8"), ("2000", "8"), ("all", "16"))
    ]
    zhu = [row for row in rows if row["method"] == "zhu"]
    assert all((row["ttc_mode_s"], row["ttc_mode_share"]) == ("4", "1.000") for row in zhu)  # Zhu's TTC* is 4 s
    pooled = next(row for row in zhu if row["condition"] == "all")
    assert (pooled["mi_condition_ttc_bits"], pooled["p_condition_ttc"]) == ("0.0000", "1.0000")
    assert all(row["p_state_gap"] == "" for row in rows if row["condition"] != "all")
    page = out.with_suffix(".md").read_text()
    assert "## SAINT-ACC, onramp: merge_inflow 400, 2000" in page and "## Zhu, onramp" in page
    assert page in done.stdout

    done = run_recipe("--methods", "zhu", "--values", "1200", "--traffic-seeds", "20002", *short)
    assert done.returncode == 0, done.stderr
    with open(out.with_suffix(".csv"), newline="") as handle:
        again = list(csv.DictReader(handle))
    assert again[:3] == rows[:3]  # SAINT-ACC's set is kept
    assert [(r["method"], r["condition"], r["traffic_seeds"]) for r in again[3:]] == [
        ("zhu", "1200", "20002"),
        ("zhu", "all", "20002"),
    ]
