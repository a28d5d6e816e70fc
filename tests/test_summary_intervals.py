"""The summaries' success interval (``stats.proportion_interval``): its coverage on simulated success rates over
seeds, measured here at the seed counts the tool uses (3: a collect's default campaign; 5; 10: a frontier's; 20),
vectorised over many studies; a vectorised twin of the function, checked equal to it on samples.

A study: n seeds, each seed's held-out success a Binomial(50, p_s) / 50 with p_s ~ Beta around the cell's mean
(concentration 20: about the spread of the quick log's cells, sd 0.06-0.09 at mean 0.8-0.9; 60: half of it; 10:
wider, where the floor is asked only in [0.2, 0.8])."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import t as student_t

from sparq_replay.stats.intervals import WILSON, proportion_interval, summary_interval, t_interval

STUDIES = 20_000
FLOOR = 0.945 - 2 * math.sqrt(0.95 * 0.05 / STUDIES)
SEEDS = (3, 5, 10, 20)


def _twin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``proportion_interval`` over studies (rows) at once."""
    n = x.shape[1]
    mean, var = x.mean(axis=1), x.var(axis=1, ddof=1) / n
    z = student_t.isf(0.025, n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        trials = mean * (1 - mean) / var
        denom = 1 + z * z / trials
        centre = (mean + z * z / (2 * trials)) / denom
        half = z * np.sqrt(mean * (1 - mean) / trials + z * z / (4 * trials * trials)) / denom
    flat = var == 0
    low = np.where(flat, mean, np.maximum(0.0, centre - half))
    high = np.where(flat, mean, np.minimum(1.0, centre + half))
    return low, high


def _studies(rng: np.random.Generator, mean: float, concentration: float, n: int) -> np.ndarray:
    p = rng.beta(mean * concentration, (1 - mean) * concentration, (STUDIES, n))
    return rng.binomial(50, p) / 50


def _coverage(mean: float, concentration: float, n: int, seed: int = 0) -> float:
    x = _studies(np.random.default_rng(seed), mean, concentration, n)
    low, high = _twin(x)
    return float(((low <= mean) & (mean <= high)).mean())


def test_the_twin_is_the_function():
    rng = np.random.default_rng(3)
    for n in SEEDS:
        x = _studies(rng, 0.8, 20, n)[:50]
        low, high = _twin(x)
        for row, lo, hi in zip(x, low, high, strict=True):
            got = proportion_interval(row)
            assert (got.low, got.high) == pytest.approx((lo, hi), abs=1e-12) and got.method == WILSON and got.n == n


@pytest.mark.parametrize("concentration", [20, 60])
def test_the_success_interval_covers_from_0_1_to_0_9(concentration):
    low = {(m, n): _coverage(m, concentration, n) for m in (0.1, 0.3, 0.5, 0.7, 0.8, 0.9) for n in SEEDS}
    bad = {k: v for k, v in low.items() if v < FLOOR}
    assert not bad, bad


def test_the_success_interval_covers_a_wide_spread_inside():
    low = {(m, n): _coverage(m, 10, n) for m in (0.2, 0.5, 0.8) for n in SEEDS}
    assert min(low.values()) >= FLOOR, low


def test_what_the_notes_say_at_the_ceiling():
    """At mean 0.95 it covers less (the notes say 0.92-0.94), and the t interval it replaced much less."""
    at_ceiling = min(_coverage(0.95, 20, n) for n in SEEDS)
    assert 0.92 <= at_ceiling < 0.945
    x = _studies(np.random.default_rng(0), 0.95, 20, 3)
    m, half = x.mean(axis=1), student_t.isf(0.025, 2) * x.std(axis=1, ddof=1) / math.sqrt(3)
    assert float(((m - half <= 0.95) & (0.95 <= m + half)).mean()) < 0.9


def test_a_summary_uses_it_for_success_and_t_for_the_rest():
    values = [0.8, 0.9, 0.86, 0.7]
    assert summary_interval("success_rate", values) == proportion_interval(values)
    assert summary_interval("cost_adj_return", values) == t_interval(values)
    assert proportion_interval([1.0, 1.0, 1.0]) == (1.0, 1.0, 1.0)
    assert math.isnan(proportion_interval([0.4])[1])
    assert 0.0 < proportion_interval([0.9, 1.0, 1.0])[1] < proportion_interval([0.9, 1.0, 1.0])[2] <= 1.0
