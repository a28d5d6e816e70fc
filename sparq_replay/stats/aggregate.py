"""The field's aggregate measures across seeds, from ``rliable`` itself (Agarwal et al., NeurIPS 2021, "Deep RL at
the edge of the statistical precipice"): the interquartile mean, the probability of improvement, and performance
profiles, each with its stratified-bootstrap 95 % interval.

Here one task (picking the cube) and one score per run (its final held-out success), so a policy's scores are a
[runs, 1] matrix. Every bootstrap is seeded (``SEED``): the same runs give the same intervals.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager

import numpy as np

SEED = 0
REPS = 2000


def _scores(values: Sequence[float]) -> np.ndarray:
    x = np.asarray([v for v in values if not np.isnan(v)], dtype=np.float64)
    return x.reshape(-1, 1)


def iqm(values: Sequence[float], reps: int = REPS) -> tuple[float, float, float]:
    """Interquartile mean of the scores and its stratified-bootstrap 95 % interval: (iqm, low, high); NaN ends for
    fewer than 2 scores."""
    from rliable import library as rly
    from rliable import metrics

    x = _scores(values)
    nan = float("nan")
    if len(x) == 0:
        return (nan, nan, nan)
    point = float(metrics.aggregate_iqm(x))
    if len(x) < 2:
        return (point, nan, nan)
    with _seeded():
        _, ci = rly.get_interval_estimates({"x": x}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps)
    return (point, float(ci["x"][0, 0]), float(ci["x"][1, 0]))


def probability_of_improvement(x: Sequence[float], y: Sequence[float], reps: int = REPS) -> tuple[float, float, float]:
    """P(X > Y) (ties count half) for a run of X against a run of Y, with its stratified-bootstrap 95 % interval;
    the runs need not be paired. NaN ends for fewer than 2 scores a side."""
    from rliable import library as rly
    from rliable import metrics

    a, b = _scores(x), _scores(y)
    nan = float("nan")
    if len(a) == 0 or len(b) == 0:
        return (nan, nan, nan)
    point = float(metrics.probability_of_improvement(a, b))
    if len(a) < 2 or len(b) < 2:
        return (point, nan, nan)
    with _seeded():
        _, ci = rly.get_interval_estimates({"xy": (a, b)},
                                           lambda s, t: np.array([metrics.probability_of_improvement(s, t)]),
                                           reps=reps)
    return (point, float(ci["xy"][0, 0]), float(ci["xy"][1, 0]))


@contextmanager
def _seeded() -> Iterator[None]:
    """Seed NumPy's global stream for rliable and give it back after: its profile bootstrap draws from it, and
    its interval estimates, given ``random_state=RandomState(0)``, did not repeat from call to call
    (measured). Also silences arch's warning that ``random_state`` will go."""
    state = np.random.get_state()
    np.random.seed(SEED)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        np.random.set_state(state)


def performance_profiles(scores: Mapping[str, Sequence[float]], taus: Sequence[float],
                         reps: int = 2000) -> list[dict[str, float | str]]:
    """Each policy's score distribution, the share of its runs scoring above each threshold tau, with its
    stratified-bootstrap 95 % band: rows (policy, tau, share, low, high)."""
    from rliable import library as rly

    data = {k: _scores(v) for k, v in scores.items() if len(_scores(v))}
    with _seeded():
        shares, bands = rly.create_performance_profile(data, np.asarray(taus, dtype=np.float64), reps=reps)
    return [{"policy": k, "tau": float(t), "share": float(shares[k][i]), "low": float(bands[k][0][i]),
             "high": float(bands[k][1][i])} for k in data for i, t in enumerate(taus)]
