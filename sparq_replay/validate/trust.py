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
from typing import Any

import numpy as np

from sparq_replay.rows import Row
from sparq_replay.stats.correlation import Correlation, rank_correlation

__all__ = ["BAND", "Correlation", "rank_correlation", "trust_points"]

BAND = 0.05
"""A replay error within +-BAND counts as close (the error map's line between trusted and not)."""


def trust_points(comparison: Sequence[dict[str, Any]], cells: Sequence[dict[str, Any]], label: dict[str, Any],
                 outcome: str = "final", replay: str = "logged", cubes: str = "log") -> list[Row]:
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
