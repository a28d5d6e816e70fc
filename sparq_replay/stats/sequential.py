"""Anytime-valid confidence sequences for a bounded mean: intervals that stay valid when the number of seeds is
chosen while looking at the data (add seeds until a verdict is decided), where a fixed-n interval is not.

The method is the hedged betting confidence sequence of Waudby-Smith & Ramdas ("Estimating means of bounded
random variables by betting", JRSS-B 86(1), 2024, Theorem 3 with the predictable plug-in bet of their Eq. 26
and the truncation c = 1/2). For outcomes in [lo, hi], rescaled to [0, 1], and each candidate mean m, two
gamblers bet that the mean is above or below m; their wealth

    K_t(m) = 1/2 prod_i (1 + l+_i (x_i - m)) + 1/2 prod_i (1 - l-_i (x_i - m))

(the two gamblers' average wealth; the paper's maximum of the two halves is smaller and equally valid) is a
nonnegative supermartingale when m is the true mean, so by Ville's inequality it exceeds 1/alpha at any time
with probability at most alpha. The confidence sequence at time t is {m : K_s(m) < 1/alpha for every s <= t}
(its running intersection), computed on a grid of m and widened by one grid step, so that the grid never makes
it narrower than the set it approximates. ``tests/test_sequential.py`` measures its coverage under optional
stopping against a fixed-n interval used the same way.

No maintained implementation fits here: ``confseq`` (PyPI, 0.0.11, 2023) ships a C++ extension that needs a
compiler at install; the method is a few lines of numpy, vectorised over many studies at once for the tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sparq_replay.stats.intervals import Interval

#: Candidate means on [0, 1]: the interval's ends are exact to one step of this grid (then widened by it).
GRID = 1001
#: Truncation of the bets, c in (0, 1): Waudby-Smith & Ramdas name 1/2 and 3/4 as defaults. 3/4 because the outcomes
#: here are held-out success rates over 50-100 cubes whose spread over seeds is small (sd about 0.1), where the
#: bet's cap, not the variance, sets the width: on such simulated outcomes (mean 0.7, sd 0.1, 2,000 studies) the
#: 95 % sequence is 0.40 wide at 10 seeds and 0.24 at 20 with c = 3/4, against 0.49 and 0.30 with 1/2; both
#: covered the mean at every seed count in all 2,000 studies.
TRUNCATION = 0.75


def _bounds(x: np.ndarray, alpha: float, grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper ends [S, T] of the running-intersection confidence sequence of each study (row) of
    outcomes ``x`` [S, T] in [0, 1]."""
    studies, steps = x.shape
    m = np.linspace(0.0, 1.0, grid)[None, :]  # [1, G]
    step = 1.0 / (grid - 1)
    log_up = np.zeros((studies, grid))
    log_down = np.zeros((studies, grid))
    alive = np.ones((studies, grid), dtype=bool)  # not yet rejected at any time
    total = np.zeros((studies, 1))
    squares = np.zeros((studies, 1))
    mu_hat = np.full((studies, 1), 0.5)
    var_hat = np.full((studies, 1), 0.25)
    low, high = np.empty((studies, steps)), np.empty((studies, steps))
    threshold = math.log(1.0 / alpha)
    for t in range(1, steps + 1):
        xt = x[:, t - 1 : t]
        # The predictable plug-in bet: from the outcomes before t only.
        lam = np.sqrt(2.0 * math.log(2.0 / alpha) / (var_hat * t * math.log(1.0 + t)))
        with np.errstate(divide="ignore"):
            lam_up = np.minimum(lam, TRUNCATION / m)
            lam_down = np.minimum(lam, TRUNCATION / (1.0 - m))
        log_up += np.log1p(lam_up * (xt - m))
        log_down += np.log1p(-lam_down * (xt - m))
        wealth = np.logaddexp(log_up, log_down) - math.log(2.0)  # log of the hedged capital, theta = 1/2
        alive &= wealth < threshold
        total += xt
        mu_hat = (0.5 + total) / (t + 1)
        squares += (xt - mu_hat) ** 2
        var_hat = (0.25 + squares) / (t + 1)
        any_alive = alive.any(axis=1)
        first = np.argmax(alive, axis=1)
        last = grid - 1 - np.argmax(alive[:, ::-1], axis=1)
        low[:, t - 1] = np.where(any_alive, np.maximum(0.0, first * step - step), np.nan)
        high[:, t - 1] = np.where(any_alive, np.minimum(1.0, last * step + step), np.nan)
    return low, high


def confidence_sequence(values: Sequence[float], alpha: float = 0.05, lo: float = 0.0, hi: float = 1.0,
                        grid: int = GRID) -> list[tuple[float, float]]:
    """The (1 - alpha) confidence sequence of the mean of outcomes bounded in [lo, hi], one (low, high) after
    each outcome, in order; valid at every time at once, so a study may stop whenever it likes."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError("give at least one outcome")
    if not hi > lo or np.any(x < lo) or np.any(x > hi) or np.any(np.isnan(x)):
        raise ValueError(f"outcomes must lie in [{lo:g}, {hi:g}]")
    low, high = _bounds(((x - lo) / (hi - lo))[None, :], alpha, grid)
    return [(lo + (hi - lo) * a, lo + (hi - lo) * b) for a, b in zip(low[0], high[0], strict=True)]


def anytime_interval(values: Sequence[float], alpha: float = 0.05, lo: float = 0.0,
                     hi: float = 1.0) -> Interval:
    """Mean and the confidence sequence's interval after the last outcome, valid under optional stopping."""
    low, high = confidence_sequence(values, alpha, lo, hi)[-1]
    return Interval(float(np.mean(values)), low, high, len(values), "anytime-valid")


def batch_bounds(x: np.ndarray, alpha: float = 0.05, lo: float = 0.0, hi: float = 1.0,
                 grid: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """The confidence sequences of many studies at once: ``x`` [studies, outcomes] in [lo, hi]; the lower and
    upper ends after each outcome, [studies, outcomes] (a coarser default grid: for simulations)."""
    low, high = _bounds((np.asarray(x, dtype=np.float64) - lo) / (hi - lo), alpha, grid)
    return lo + (hi - lo) * low, lo + (hi - lo) * high
