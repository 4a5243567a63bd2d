"""Spearman's rank correlation used by the calibration recipes (pure functions: no SUMO)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from saint_torchrl.reproduction.ranks import mean_ranks, rank_correlation

# small integers: ties are common (the case mean ranks exist for) and x**3 + x is exact
finite = st.integers(min_value=-50, max_value=50)
pairs = st.integers(min_value=2, max_value=30).flatmap(
    lambda n: st.tuples(st.lists(finite, min_size=n, max_size=n), st.lists(finite, min_size=n, max_size=n))
)


def test_known_values():
    assert rank_correlation([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert rank_correlation([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # a textbook case with one swapped pair: 1 - 6 * 2 / (5 * 24) = 0.9
    assert rank_correlation([1, 2, 3, 4, 5], [1, 2, 3, 5, 4]) == pytest.approx(0.9)
    assert rank_correlation([1, 2, 3], [7, 7, 7]) == 0.0
    assert mean_ranks([5, 5, 5]).tolist() == [1.0, 1.0, 1.0]


def test_bad_lengths_are_refused():
    with pytest.raises(ValueError, match="equal length"):
        rank_correlation([1, 2, 3], [1, 2])
    with pytest.raises(ValueError, match=">= 2"):
        rank_correlation([1], [1])


@settings(deadline=None)  # the deadline would time the machine's load, not the code
@given(pairs)
def test_bounded_symmetric_and_blind_to_monotone_rescaling(pair):
    x, y = pair
    rho = rank_correlation(x, y)
    assert -1.0 - 1e-9 <= rho <= 1.0 + 1e-9
    assert rank_correlation(y, x) == pytest.approx(rho, abs=1e-9)
    # only the order matters: a strictly increasing, non-linear map of x leaves rho unchanged
    assert rank_correlation([v**3 + v for v in x], y) == pytest.approx(rho, abs=1e-9)


@settings(deadline=None)
@given(st.lists(finite, min_size=1, max_size=30))
def test_mean_ranks_sum_like_plain_ranks(values):
    ranks = mean_ranks(values)
    n = len(values)
    assert float(ranks.sum()) == pytest.approx(n * (n - 1) / 2)
    for a, ra in zip(values, ranks.tolist()):
        for b, rb in zip(values, ranks.tolist()):
            if a < b:
                assert ra < rb
