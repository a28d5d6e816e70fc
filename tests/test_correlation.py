"""Spearman's rho and its bootstrap interval over points (``stats.correlation``): tune's screen verdict and
validate's trust diagnostic rest on it, so its coverage is measured here, simulated and vectorised."""

from __future__ import annotations

import math

import numpy as np

from sparq_replay.stats.correlation import MIN_INTERVAL_POINTS, _bootstrap_rhos, rank_correlation


def test_the_bootstrap_interval_covers_spearmans_rho_of_a_bivariate_normal():
    """16 candidates (tune's measurement), correlations 0 and 0.6 (Spearman's rho 6/pi asin(r/2)); 300 studies a
    case (Monte Carlo sd 0.013): measured 0.935-0.975 at 400 studies for n = 8, 12, 16 and r = 0, 0.5, 0.8."""
    rng = np.random.default_rng(11)
    for r in (0.0, 0.6):
        truth = 6 / math.pi * math.asin(r / 2)
        covered = 0
        for _ in range(300):
            x, y = rng.multivariate_normal([0, 0], [[1, r], [r, 1]], 16).T
            boot = _bootstrap_rhos(x, y, rng.integers(0, 16, (1000, 16)))
            low, high = np.percentile(boot, [2.5, 97.5])
            covered += low <= truth <= high
        assert covered / 300 >= 0.91, (r, covered / 300)


def test_too_few_points_give_rho_without_an_interval():
    three = rank_correlation([1, 2, 3], [2, 4, 9])
    assert three.rho == 1.0 and math.isnan(three.low) and math.isnan(three.high)  # not the collapsed [1, 1]
    enough = rank_correlation(list(range(MIN_INTERVAL_POINTS)), [0, 2, 1, 3, 5, 4])
    assert enough.low <= enough.rho <= enough.high and not math.isnan(enough.low)


def test_scores_equal_but_for_float_rounding_are_ties():
    """Two candidates' online means of the same shares summed in another order differ in their last bits (found on
    the quick study: two 0.758s ranked apart, rho 0.835 instead of 0.842); they rank as a tie."""
    from scipy.stats import spearmanr

    noisy = [0.1 + 0.2, 0.3, 0.5, 0.7, 0.2, 0.9]  # 0.30000000000000004 and 0.3
    assert noisy[0] != noisy[1]
    y = [0.4, 0.1, 0.5, 0.8, 0.3, 0.6]
    assert rank_correlation(noisy, y).rho == spearmanr([0.3, 0.3, 0.5, 0.7, 0.2, 0.9], y).statistic
    assert rank_correlation(noisy, y).rho != spearmanr(noisy, y).statistic
