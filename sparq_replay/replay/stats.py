"""Statistics over seeds: means with 95 % bootstrap confidence intervals, and the Pareto front."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.stats import bootstrap

#: Fewer seeds than this and a bootstrap interval says little; the outputs say so.
MIN_SEEDS_FOR_CI = 5


def mean_ci(values: Sequence[float], confidence: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """Mean and a percentile-bootstrap CI (scipy.stats.bootstrap, 10,000 resamples) over the values.

    One value gives (v, NaN, NaN); identical values give a zero-width interval.
    """
    x = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
    if len(x) == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if len(x) == 1:
        return (mean, math.nan, math.nan)
    if np.ptp(x) == 0:
        return (mean, mean, mean)
    res = bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=10_000, method="percentile",
                    rng=np.random.default_rng(seed))
    return (mean, float(res.confidence_interval.low), float(res.confidence_interval.high))


def pareto_mask(cost: Sequence[float], value: Sequence[float]) -> list[bool]:
    """True for points no other point dominates (cost no higher and value no lower, one strictly)."""
    c, v = np.asarray(cost, dtype=float), np.asarray(value, dtype=float)
    out = []
    for i in range(len(c)):
        dominated = np.any((c <= c[i]) & (v >= v[i]) & ((c < c[i]) | (v > v[i])))
        out.append(not bool(dominated) and not math.isnan(v[i]))
    return out
