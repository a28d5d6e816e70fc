"""The anytime-valid confidence sequence: coverage under optional stopping, measured on thousands of simulated
studies with a known mean, beside a fixed-n interval used with the same stopping rule, which falls short."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest
from scipy import stats as st

from sparq_replay.stats.sequential import anytime_interval, batch_bounds, confidence_sequence

STUDIES, FIRST, MAX_SEEDS = 2000, 3, 20


def _stop_when_decided(low: np.ndarray, high: np.ndarray, threshold: float) -> np.ndarray:
    """The sequential rule of an online frontier: from FIRST seeds on, stop at the first seed count whose interval
    excludes ``threshold`` (a verdict decided), else at MAX_SEEDS; the index of the stop per study."""
    decided = (low > threshold) | (high < threshold)
    decided[:, : FIRST - 1] = False
    return np.where(decided.any(axis=1), np.argmax(decided, axis=1), MAX_SEEDS - 1)


def _fixed_n_t_interval(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A Student-t 95 % interval recomputed at every n, as if n had been fixed in advance."""
    n = np.arange(1, x.shape[1] + 1)
    mean = np.cumsum(x, axis=1) / n
    var = (np.cumsum(x**2, axis=1) - n * mean**2) / np.maximum(n - 1, 1)
    half = st.t.ppf(0.975, np.maximum(n - 1, 1)) * np.sqrt(np.maximum(var, 0) / n)
    half[:, 0] = np.inf
    return mean - half, mean + half


@pytest.mark.parametrize(("truth", "draw"), [
    (0.5, lambda rng, size: rng.binomial(1, 0.5, size).astype(float)),       # success of one evaluation cube
    (0.7, lambda rng, size: rng.binomial(50, 0.7, size) / 50.0),             # held-out success over 50 cubes
    (0.5, lambda rng, size: rng.beta(0.3, 0.3, size)),                      # mass near both ends
])
def test_coverage_under_optional_stopping_is_nominal_and_a_fixed_n_interval_falls_short(truth, draw):
    rng = np.random.default_rng(0)
    x = draw(rng, (STUDIES, MAX_SEEDS))
    low, high = batch_bounds(x)
    stop = _stop_when_decided(low, high, truth)  # the worst rule: stop as soon as the truth looks excluded
    rows = np.arange(STUDIES)
    covered = (low[rows, stop] <= truth) & (truth <= high[rows, stop])
    mc = 3 * math.sqrt(0.95 * 0.05 / STUDIES)  # three Monte Carlo standard errors
    assert covered.mean() >= 0.95 - mc, covered.mean()
    # Covered at every seed count at once (the running intersection), not only where the rule stopped:
    always = ((low <= truth) & (truth <= high)).all(axis=1)
    assert always.mean() >= 0.95 - mc
    t_low, t_high = _fixed_n_t_interval(x)
    t_stop = _stop_when_decided(t_low, t_high, truth)
    t_covered = (t_low[rows, t_stop] <= truth) & (truth <= t_high[rows, t_stop])
    assert t_covered.mean() < 0.95 - mc, t_covered.mean()  # the fixed-n interval, peeked at, does not hold


def test_intervals_nest_shrink_and_hold_a_sure_mean():
    cs = confidence_sequence([1.0] * 30)
    lows, highs = zip(*cs, strict=True)
    assert all(a <= b for a, b in pairwise(lows))  # running intersection: never widens
    assert all(a >= b for a, b in pairwise(highs))
    assert highs[-1] == 1.0 and lows[-1] > 0.75
    mean, low, high = anytime_interval([0.2, 0.4, 0.3, 0.5, 0.35], lo=0.0, hi=1.0)
    assert low < mean < high and high - low > 0.3  # five outcomes decide little, and it says so


def test_differences_on_minus_one_to_one_and_bad_input():
    mean, low, high = anytime_interval([0.3] * 40, lo=-1.0, hi=1.0)
    assert low > 0.0 and mean == pytest.approx(0.3) and low <= 0.3 <= high
    for bad in ([], [1.5], [float("nan")]):
        with pytest.raises(ValueError):
            confidence_sequence(bad)
