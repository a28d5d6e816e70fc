"""Spearman's rank correlation with a bootstrap interval over the points: does one ranking follow another?

``validate``'s trust diagnostic (the action gap against the replay's error) and ``tune``'s screen (the replay's
scores of candidates against their online scores) both ask it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata, spearmanr

#: Fewer pairs than this and no interval: resamples of 3 to 5 points mostly repeat one ranking, so the percentile
#: interval collapses (three points in the same order give [1, 1]). From 8 points on its coverage is measured
#: (``tests/test_correlation.py``).
MIN_INTERVAL_POINTS = 6


@dataclass(frozen=True)
class Correlation:
    """Spearman's rho with its 95 % bootstrap interval over ``points``."""

    rho: float
    low: float
    high: float
    points: int


#: Decimals two scores must share to be a tie (far below any difference a score of held-out cubes can show).
TIE_DECIMALS = 12


def rank_correlation(x: Sequence[float], y: Sequence[float], resamples: int = 10_000, seed: int = 0) -> Correlation:
    """Spearman's rho between ``x`` and ``y`` (pairs with a NaN left out) and a percentile-bootstrap 95 % interval
    from resampling the pairs; rho NaN where fewer than 3 pairs or no spread, the interval NaN below
    ``MIN_INTERVAL_POINTS``."""
    pairs = [(a, b) for a, b in zip(x, y, strict=True) if not (math.isnan(a) or math.isnan(b))]
    nan = float("nan")
    if len(pairs) < 3:
        return Correlation(nan, nan, nan, len(pairs))
    # Scores equal but for float rounding (means of shares of 50 cubes summed in another order) are ties: ranked
    # as such, not in the order of their last bits.
    xs, ys = (np.round(np.array([p[i] for p in pairs]), TIE_DECIMALS) for i in (0, 1))
    if np.ptp(xs) == 0 or np.ptp(ys) == 0:
        return Correlation(nan, nan, nan, len(pairs))
    rho = float(spearmanr(xs, ys).statistic)
    if len(pairs) < MIN_INTERVAL_POINTS:
        return Correlation(rho, nan, nan, len(pairs))
    rng = np.random.default_rng(seed)
    boot = _bootstrap_rhos(xs, ys, rng.integers(0, len(pairs), (resamples, len(pairs))))
    low, high = np.percentile(boot, [2.5, 97.5]) if boot.size else (nan, nan)
    return Correlation(rho, float(low), float(high), len(pairs))


def _bootstrap_rhos(xs: np.ndarray, ys: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Spearman's rho of every resample (a row of ``index``), vectorised: the Pearson correlation of the rows'
    average ranks, as ``spearmanr`` computes it; resamples without spread in x or y are left out."""
    bx, by = xs[index], ys[index]
    keep = (np.ptp(bx, axis=1) > 0) & (np.ptp(by, axis=1) > 0)
    rx, ry = rankdata(bx[keep], axis=1), rankdata(by[keep], axis=1)
    rx -= rx.mean(axis=1, keepdims=True)
    ry -= ry.mean(axis=1, keepdims=True)
    return (rx * ry).sum(axis=1) / np.sqrt((rx * rx).sum(axis=1) * (ry * ry).sum(axis=1))
