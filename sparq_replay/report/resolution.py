"""Whether a front's seeds resolve it: at each budget, is the best policy told from the next one?

A front of few seeds a cell (the main job's four) can show differences between policies that its intervals do not
support. This says so in one sentence, and what a user could do about it, by a stated rule: at a budget, the best
policy is *told from* the next when its success interval lies wholly above the next one's; where it is not, an
interval's half-width shrinks about as one over the square root of the seeds, so the seeds that would bring the
median half-width down to the gap between the two are ``seeds × (half-width / gap)²`` (at most
:data:`MOST_SUGGESTED`: past that, the two are close enough that no front of this kind separates them). The
sentence is advice; the seeds a user gives are always the ones run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from statistics import median
from typing import Any

MOST_SUGGESTED = 40
"""Past this many seeds a cell a suggestion is not made: the policies are said to be too close to tell apart."""


def _told_apart(best: dict[str, Any], nxt: dict[str, Any]) -> bool:
    return best["success_rate_ci_low"] > nxt["success_rate_ci_high"]


def resolution_note(rows: Sequence[dict[str, Any]]) -> str | None:
    """One sentence on whether each budget's best policy is told from the next, from a front's summary rows
    (``success_rate`` and its interval, ``seeds``, ``budget_pct``); None when no budget has two policies."""
    budgets = sorted({r["budget_pct"] for r in rows if r["budget_pct"] > 0})
    pairs = []
    for b in budgets:
        at = sorted((r for r in rows if r["budget_pct"] == b), key=lambda r: -r["success_rate"])
        if len(at) >= 2:
            pairs.append((b, at[0], at[1]))
    if not pairs:
        return None
    seeds = min(r["seeds"] for r in rows)
    half = median((r["success_rate_ci_high"] - r["success_rate_ci_low"]) / 2 for r in rows if r["budget_pct"] > 0)
    open_ = [(b, best, nxt) for b, best, nxt in pairs if not _told_apart(best, nxt)]
    if not open_:
        return (f"At {seeds} seeds a cell the best policy at every budget is told from the next by its interval: "
                "more seeds would not change the order.")
    where = ", ".join(f"{b:g} % ({best['policy']} {best['success_rate']:.2f} against {nxt['policy']} "
                      f"{nxt['success_rate']:.2f})" for b, best, nxt in open_)
    gap = median(best["success_rate"] - nxt["success_rate"] for _, best, nxt in open_)
    needed = math.ceil(seeds * (half / gap) ** 2) if gap > 0 else math.inf
    advice = (f"about `--n-seeds {needed}` would bring the median half-width ({half:.2f}) to the median gap "
              f"between them ({gap:.2f})" if needed <= MOST_SUGGESTED else
              f"their median gap ({gap:.2f}) is too small against the median half-width ({half:.2f}) for "
              f"{MOST_SUGGESTED} seeds a cell to tell them apart")
    return (f"At {seeds} seeds a cell the best policy is not told from the next at {where}: read their order as "
            f"undecided; {advice}.")
