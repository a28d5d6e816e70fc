"""The explainer's measures as pure functions of arrays, so that each is tested on inputs with known answers."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def uniformity_index(mass: Sequence[float]) -> float:
    """How evenly a non-negative quantity spreads over bins: normalised Shannon entropy in [0, 1].

    1 = the same in every bin; 0 = all of it in one bin. Negative entries count as 0 (a bin where asking
    loses holds no value). NaN when there is nothing to spread.
    """
    m = np.clip(np.nan_to_num(np.asarray(mass, dtype=np.float64)), 0.0, None)
    total = m.sum()
    if len(m) < 2 or total <= 0:
        return math.nan
    p = m[m > 0] / total
    return float(-(p * np.log(p)).sum() / math.log(len(m)))


def crossing(ns: Sequence[float], values: Sequence[float], target: float) -> float:
    """The smallest n at which ``values`` reaches ``target``, interpolating linearly in log(1 + n).

    ``ns`` ascending. NaN if never reached; ``ns[0]`` if reached at the first point.
    """
    n = np.asarray(ns, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    for i in range(len(n)):
        if v[i] >= target:
            if i == 0:
                return float(n[0])
            x0, x1 = math.log1p(n[i - 1]), math.log1p(n[i])
            frac = (target - v[i - 1]) / (v[i] - v[i - 1]) if v[i] != v[i - 1] else 1.0
            return float(math.expm1(x0 + frac * (x1 - x0)))
    return math.nan


@dataclass(frozen=True)
class Saturation:
    """Where success saturates as labels grow."""

    plateau: float
    n95: float
    n95_ci_low: float
    n95_ci_high: float


def n95(ns: Sequence[float], success: np.ndarray, fraction: float = 0.95, resamples: int = 2000,
        seed: int = 0) -> Saturation:
    """n95 from success[seed, n] on the label grid ``ns``: plateau = mean success at the largest n; n95 = the
    labels at which the seed-mean curve reaches ``fraction`` x plateau. The CI resamples seeds (percentile
    bootstrap), recomputing plateau and crossing each time."""
    s = np.asarray(success, dtype=np.float64)
    curve = s.mean(axis=0)
    plateau = float(curve[-1])
    point = crossing(ns, curve, fraction * plateau)
    if s.shape[0] < 2:
        return Saturation(plateau, point, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(resamples):
        c = s[rng.integers(0, s.shape[0], s.shape[0])].mean(axis=0)
        boots.append(crossing(ns, c, fraction * c[-1]))
    b = np.asarray(boots)
    b = b[~np.isnan(b)]
    if len(b) == 0:
        return Saturation(plateau, point, math.nan, math.nan)
    return Saturation(plateau, point, float(np.percentile(b, 2.5)), float(np.percentile(b, 97.5)))


@dataclass(frozen=True)
class Allocation:
    """How a stream of queries is spread over a run of ``steps`` steps."""

    queries: int
    window: int
    mean_per_window: float
    fano: float
    largest_burst: int
    longest_gap: int


def allocation(query_steps: Sequence[int], steps: int, window: int) -> Allocation:
    """Queries per tumbling window of ``window`` steps and their Fano factor (variance / mean: 1 for a
    Poisson stream, < 1 smoother, > 1 burstier); the largest count in any ``window`` consecutive steps
    (sliding); the longest run of steps without a query (run start and end included)."""
    q = np.sort(np.asarray(query_steps, dtype=np.int64))
    counts = np.bincount(q // window, minlength=math.ceil(steps / window)) if len(q) else np.zeros(
        math.ceil(steps / window), dtype=np.int64)
    mean = float(counts.mean())
    fano = float(counts.var() / mean) if mean > 0 else math.nan
    if len(q):
        hits = np.zeros(steps + 1, dtype=np.int64)
        np.add.at(hits, q + 1, 1)
        cum = np.cumsum(hits)
        w = min(window, steps)
        burst = int((cum[w:] - cum[:-w]).max())
        edges = np.concatenate([[-1], q, [steps]])
        gap = int((np.diff(edges) - 1).max())
    else:
        burst, gap = 0, steps
    return Allocation(len(q), window, mean, fano, burst, gap)
