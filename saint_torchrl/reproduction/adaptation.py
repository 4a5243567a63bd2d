"""How much trained agents adapt: the modal action's share and the traffic-action mutual information, numpy only.

The paper's premise is that the best TTC* depends on the traffic, so a trained TTC agent
should move its TTC* with it. Two readings answer "does it?" with numbers
(``recipes/policy_actions.py`` plays the episodes, ``docs/agent_adaptation.md`` has them):

- :func:`modal_share`: the share of an agent's decisions that take its most frequent
  action (1.0: the agent never changes its choice).
- :func:`mutual_information_test`: the mutual information I(X; A), in bits, between the
  actions ``A`` and a label ``X`` of each decision, with the evidence that it is not zero.
  ``X`` is either the traffic condition (the varied setting's value: the most direct
  reading of "does TTC* move with the traffic") or the traffic state the agent acted on,
  discretised by :func:`quantile_states`.

The state. Of the 13 observed features, :data:`STATE_FEATURES` (the mainline and
non-mainline density and space-mean speed: the traffic, not the vehicles' makeup) are each
cut at their empirical quantiles into ``bins`` bins (tied quantiles merge bins, so a
feature that does not vary is one bin), and a state is the cell of the joint bins (at most
``bins ** 4``, 81 cells at 3 bins). Features 11 and 12 (the TTC* and gap in force) are left
out on purpose: they are the agent's own previous actions, and a greedy agent's action is a
function of its observation, so with them the mutual information would measure how the
agent keeps its choice, not how it reads the traffic.

The estimator. The plug-in estimate on the counts is biased upwards (it is positive for
independent variables); :func:`mutual_information` subtracts the Miller-Madow bias,
``(K_XA - K_X - K_A + 1) / (2 N ln 2)`` bits with ``K`` the occupied cells and ``N`` the
decisions, so it can come out slightly below 0 where there is nothing. The evidence is a
permutation null: the actions are re-paired with the labels at random and the same
estimate taken (``permutations`` times, from a seeded generator). With ``groups``
(one label per episode) whole episodes' action sequences are permuted among episodes of
equal length, so the null keeps each episode's autocorrelation: decisions one second apart
are not independent, and an i.i.d. shuffle would call any two slowly varying sequences
related. The p-value is ``(1 + #(null >= observed)) / (1 + permutations)``, never 0.

Examples:
    >>> import numpy as np
    >>> condition = np.repeat([400.0, 1200.0, 2000.0], 100)  # 3 episodes of 100 decisions
    >>> ttc = np.repeat([1, 5, 9], 100)  # a TTC* that moves with the merging flow
    >>> test = mutual_information_test(condition, ttc, permutations=200, seed=0)
    >>> round(test.bits, 2), test.bits == test.action_entropy_bits, test.p_value < 0.01  # all of H(A): log2(3)
    (1.59, True, True)
    >>> modal_share(ttc)
    (1.0, 0.3333333333333333)
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence

import numpy as np

__all__ = [
    "STATE_FEATURES",
    "MITest",
    "entropy",
    "modal_share",
    "mutual_information",
    "mutual_information_test",
    "quantile_states",
]

logger = logging.getLogger(__name__)

# the observed features (environment.traffic.FEATURES) whose joint quantile bins are the traffic state
STATE_FEATURES = ("mainline_density", "mainline_speed", "non_mainline_density", "non_mainline_speed")
_LN2 = float(np.log(2.0))


def _codes(labels: Sequence | np.ndarray, name: str) -> tuple[np.ndarray, int]:
    """``labels`` as integer codes 0..K-1 (in sorted order of the labels) and K."""
    values = np.asarray(labels)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"{name} must be a non-empty sequence of labels, got shape {values.shape}")
    uniques, codes = np.unique(values, return_inverse=True)
    return codes.reshape(-1), len(uniques)


def _entropy_of_counts(counts: np.ndarray) -> tuple[float, int]:
    """Plug-in entropy in bits of a count vector, and how many cells are occupied."""
    occupied = counts[counts > 0].astype(np.float64)
    p = occupied / occupied.sum()
    return float(-(p * np.log2(p)).sum()) + 0.0, len(occupied)


def modal_share(actions: Sequence | np.ndarray) -> tuple[float, float]:
    """The most frequent action (the smallest one if tied) and the share of decisions that take it.

    Examples:
        >>> modal_share([3, 3, 8, 3])
        (3.0, 0.75)
    """
    values, counts = np.unique(np.asarray(actions, dtype=np.float64), return_counts=True)
    if len(values) == 0:
        raise ValueError("actions must be a non-empty sequence")
    best = int(np.argmax(counts))  # the first maximum: the smallest tied value
    return float(values[best]), float(counts[best] / counts.sum())


def entropy(labels: Sequence | np.ndarray, *, corrected: bool = True) -> float:
    """H(labels) in bits: plug-in, plus Miller-Madow's ``(K - 1) / (2 N ln 2)`` when ``corrected``.

    Examples:
        >>> entropy([0, 1, 0, 1], corrected=False), entropy([7, 7, 7])
        (1.0, 0.0)
    """
    codes, k = _codes(labels, "labels")
    h, occupied = _entropy_of_counts(np.bincount(codes, minlength=k))
    return h + (occupied - 1) / (2 * len(codes) * _LN2) if corrected else h


def _prepared(x: Sequence | np.ndarray, actions: Sequence | np.ndarray) -> tuple:
    """The codes of ``x`` and ``actions``, their numbers of labels and marginal entropies: :func:`_mi`'s arguments."""
    (xc, kx), (yc, ky) = _codes(x, "x"), _codes(actions, "actions")
    if len(xc) != len(yc):
        raise ValueError(f"x and actions must have the same length, got {len(xc)} and {len(yc)}")
    hx, hy = _entropy_of_counts(np.bincount(xc, minlength=kx)), _entropy_of_counts(np.bincount(yc, minlength=ky))
    return xc, kx, yc, ky, hx, hy


def _mi(x: np.ndarray, kx: int, y: np.ndarray, ky: int, hx: tuple[float, int], hy: tuple[float, int]) -> tuple:
    """(Miller-Madow MI, plug-in MI) in bits of codes ``x``, ``y`` whose marginal entropies are ``hx``, ``hy``."""
    hxy, kxy = _entropy_of_counts(np.bincount(x * ky + y, minlength=kx * ky))
    plugin = hx[0] + hy[0] - hxy
    return plugin - (kxy - hx[1] - hy[1] + 1) / (2 * len(x) * _LN2), plugin


def mutual_information(x: Sequence | np.ndarray, actions: Sequence | np.ndarray, *, corrected: bool = True) -> float:
    """I(x; actions) in bits from the counts: plug-in, less the Miller-Madow bias when ``corrected``.

    Examples:
        >>> mutual_information([0, 0, 1, 1], [5, 5, 9, 9], corrected=False)
        1.0
        >>> mutual_information([0, 1, 0, 1], [5, 5, 5, 5])
        0.0
    """
    corrected_mi, plugin = _mi(*_prepared(x, actions))
    return float(corrected_mi if corrected else plugin) + 0.0


def quantile_states(features: np.ndarray, bins: int = 3) -> np.ndarray:
    """One state label per row of ``features`` [decisions, features]: the cell of its per-feature quantile bins.

    Each column is cut at its ``1/bins, 2/bins, ...`` empirical quantiles (tied cut points
    merge, so a constant column is one bin); the label of a row is the index of its tuple
    of bins among the tuples that occur (0, 1, ... in lexicographic order).

    Examples:
        >>> quantile_states(np.array([[0.1, 5.0], [0.2, 5.0], [0.9, 5.0], [0.8, 5.0]]), bins=2).tolist()
        [0, 0, 1, 1]
    """
    data = np.asarray(features, dtype=np.float64)
    if data.ndim != 2 or len(data) == 0:
        raise ValueError(f"features must be a non-empty 2-D array [decisions, features], got shape {data.shape}")
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    cuts = [np.unique(np.quantile(column, np.arange(1, bins) / bins)) for column in data.T]
    cells = np.stack([np.searchsorted(edges, column, side="right") for edges, column in zip(cuts, data.T)], axis=1)
    return np.unique(cells, axis=0, return_inverse=True)[1].reshape(-1)


@dataclasses.dataclass(frozen=True)
class MITest:
    """I(X; A) with its permutation evidence (:func:`mutual_information_test`); every number in bits.

    Examples:
        >>> test = mutual_information_test([0, 0, 1, 1], [2, 2, 2, 2], permutations=10)
        >>> test.bits, test.p_value, test.action_entropy_bits
        (0.0, 1.0, 0.0)
    """

    bits: float  # Miller-Madow estimate
    plugin_bits: float  # the plug-in estimate, biased upwards
    action_entropy_bits: float  # H(A), Miller-Madow: the most ``bits`` can be
    null_p95_bits: float  # the 95th percentile of the estimate under the permutation null
    p_value: float  # (1 + #(null >= observed)) / (1 + permutations)
    samples: int  # decisions
    permutations: int  # draws of the null


def _group_rows(groups: Sequence | np.ndarray, n: int) -> np.ndarray:
    """The positions of each group, one row per group [groups, decisions per group]; the groups must be equal."""
    codes, k = _codes(groups, "groups")
    if len(codes) != n:
        raise ValueError(f"groups must give one label per decision ({n}), got {len(codes)}")
    sizes = np.bincount(codes, minlength=k)
    if len(set(sizes.tolist())) != 1:
        raise ValueError(f"groups must all hold as many decisions (whole episodes permute), got sizes {sorted(sizes)}")
    return np.argsort(codes, kind="stable").reshape(k, -1)


def mutual_information_test(
    x: Sequence | np.ndarray,
    actions: Sequence | np.ndarray,
    *,
    groups: Sequence | np.ndarray | None = None,
    permutations: int = 1000,
    seed: int = 0,
) -> MITest:
    """I(x; actions) (Miller-Madow, bits) and its permutation null; deterministic for a ``seed``.

    Args:
        x: one label per decision: the traffic condition, or a state of :func:`quantile_states`.
        actions: the action of each decision (its index or its value).
        groups: one label per decision naming its episode: the null permutes whole episodes'
            action sequences (all of equal length); None permutes single decisions.
        permutations: draws of the null (>= 1).
        seed: the seed of the generator that draws them.

    Examples:
        >>> rng = np.random.default_rng(1)
        >>> state, action = rng.integers(0, 4, 400), rng.integers(0, 3, 400)  # unrelated
        >>> test = mutual_information_test(state, action, permutations=200, seed=0)
        >>> abs(test.bits) < 0.02, test.p_value > 0.05, test.plugin_bits > test.bits
        (True, True, True)
    """
    if isinstance(permutations, bool) or not isinstance(permutations, (int, np.integer)) or permutations < 1:
        raise ValueError(f"permutations must be an integer >= 1, got {permutations!r}")
    xc, kx, yc, ky, hx, hy = _prepared(x, actions)
    rows = None if groups is None else _group_rows(groups, len(xc))
    observed, plugin = _mi(xc, kx, yc, ky, hx, hy)
    rng = np.random.default_rng(seed)
    null = np.empty(permutations)
    shuffled = np.empty_like(yc)
    for i in range(permutations):
        if rows is None:
            shuffled = yc[rng.permutation(len(yc))]
        else:  # episode g takes the action sequence of episode order[g]
            shuffled[rows.reshape(-1)] = yc[rows[rng.permutation(len(rows))].reshape(-1)]
        null[i] = _mi(xc, kx, shuffled, ky, hx, hy)[0]
    exceed = int(np.count_nonzero(null >= observed - 1e-12))  # ties count against the observation
    h_action = hy[0] + (hy[1] - 1) / (2 * len(yc) * _LN2)
    logger.debug("I = %.4f bits over %d decisions, p = %.4f", observed, len(xc), (1 + exceed) / (1 + permutations))
    return MITest(
        bits=float(observed) + 0.0,
        plugin_bits=float(plugin) + 0.0,
        action_entropy_bits=float(h_action),
        null_p95_bits=float(np.quantile(null, 0.95)) + 0.0,
        p_value=(1 + exceed) / (1 + permutations),
        samples=len(xc),
        permutations=int(permutations),
    )
