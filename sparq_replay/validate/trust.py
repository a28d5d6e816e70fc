"""Does a replay cell's own diagnostic predict its error? The action gap against validate's measured errors.

A replay cell reports its **action gap** (``replay.cell``: how far its own proposals are from the logged actions
it trains on). A validation measures each (policy, budget)'s replay error against online runs of the same seeds.
Over many validated (log, policy, budget) points, the diagnostic is useful if it ranks the points by the size of
their error: Spearman's rank correlation between the mean action gap and |replay - online|, with a bootstrap
interval over the points (the points are resampled, so the interval says how much the correlation rests on a few
of them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import spearmanr

BAND = 0.05
"""A replay error within +-BAND counts as close (the error map's line between trusted and not)."""


@dataclass(frozen=True)
class Correlation:
    """Spearman's rho with its 95 % bootstrap interval over ``points``."""

    rho: float
    low: float
    high: float
    points: int


def rank_correlation(x: Sequence[float], y: Sequence[float], resamples: int = 10_000, seed: int = 0) -> Correlation:
    """Spearman's rho between ``x`` and ``y`` (pairs with a NaN left out) and a percentile-bootstrap 95 % interval
    from resampling the pairs; NaN where fewer than 3 pairs or no spread."""
    pairs = [(a, b) for a, b in zip(x, y, strict=True) if not (math.isnan(a) or math.isnan(b))]
    nan = float("nan")
    if len(pairs) < 3:
        return Correlation(nan, nan, nan, len(pairs))
    xs, ys = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    if np.ptp(xs) == 0 or np.ptp(ys) == 0:
        return Correlation(nan, nan, nan, len(pairs))
    rho = float(spearmanr(xs, ys).statistic)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(resamples):
        i = rng.integers(0, len(pairs), len(pairs))
        if np.ptp(xs[i]) > 0 and np.ptp(ys[i]) > 0:
            boot.append(spearmanr(xs[i], ys[i]).statistic)
    low, high = np.percentile(boot, [2.5, 97.5]) if boot else (nan, nan)
    return Correlation(rho, float(low), float(high), len(pairs))


def trust_points(comparison: Sequence[dict[str, Any]], cells: Sequence[dict[str, Any]], label: dict[str, Any],
                 outcome: str = "final", replay: str = "logged", cubes: str = "log") -> list[dict[str, Any]]:
    """One point per (policy, budget) of a validation: its measured replay error (``comparison``: validate's
    summary rows) beside the mean action gap of its replay cells (``cells``: the replay folder's frontier rows,
    over the seeds the comparison paired), tagged with ``label`` (e.g. the reward and the base log)."""
    out = []
    for c in comparison:
        if (c["outcome"], c["replay"], c["cubes"]) != (outcome, replay, cubes):
            continue
        gaps = [r["action_gap"] for r in cells if r["policy"] == c["policy"] and r["budget_pct"] == c["budget_pct"]
                and r.get("action_gap") is not None]
        out.append({**label, "policy": c["policy"], "budget_pct": c["budget_pct"], "online": c["online"],
                    "replay": c["replay_mean"], "error": c["diff"], "error_low": c["diff_ci_low"],
                    "error_high": c["diff_ci_high"], "seeds": c["paired_seeds"],
                    "action_gap": float(np.mean(gaps)) if gaps else math.nan,
                    "close": abs(c["diff"]) <= BAND,
                    "shown_close": -BAND <= c["diff_ci_low"] and c["diff_ci_high"] <= BAND})
    return out
