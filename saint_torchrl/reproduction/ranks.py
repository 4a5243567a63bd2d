"""Spearman's rank correlation, for the calibration recipes' "grows with the inflow" checks.

A calibration sweep has a handful of grid points (inflows, entry flows), so the question
"do near collisions grow with the inflow?" is a question about order, not about a
linear fit: Spearman's rank correlation answers it without assuming a shape. Written
here because none of the chosen dependencies (torch, torchrl, tensordict, numpy) has
one, and SciPy would be a dependency for five lines.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["mean_ranks", "rank_correlation"]


def mean_ranks(values: Sequence[float]) -> torch.Tensor:
    """The 0-based ranks of ``values``; tied values share the mean of their ranks.

    Examples:
        >>> mean_ranks([10.0, 30.0, 20.0, 30.0]).tolist()
        [0.0, 2.5, 1.0, 2.5]
    """
    data = torch.as_tensor(values, dtype=torch.float64)
    ranks = torch.empty_like(data)
    ranks[data.argsort(stable=True)] = torch.arange(len(data), dtype=torch.float64)
    for value in data.unique():
        tied = data == value
        ranks[tied] = ranks[tied].mean()
    return ranks


def rank_correlation(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (Pearson's on their mean ranks).

    Returns 0.0 when either sequence is constant (no order to correlate), so a flat
    response reads as "does not grow" rather than as NaN.

    Raises:
        ValueError: if ``x`` and ``y`` differ in length or hold fewer than two values.

    Examples:
        >>> rank_correlation([200, 600, 1000], [5.0, 9.0, 40.0])
        1.0
        >>> rank_correlation([200, 600, 1000], [3.0, 3.0, 3.0])
        0.0
    """
    if len(x) != len(y) or len(x) < 2:
        raise ValueError(f"rank_correlation needs two sequences of equal length >= 2, got {len(x)} and {len(y)}")
    rx, ry = mean_ranks(x), mean_ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    scale = float((rx.square().sum() * ry.square().sum()).sqrt())
    return float((rx * ry).sum()) / scale if scale > 0 else 0.0
