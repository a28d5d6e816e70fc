"""Terminal tables in the paper's Table 1 format (rich)."""

from __future__ import annotations

import math
from typing import Any

import pyarrow as pa
from rich.console import Group
from rich.table import Table

from sparq_replay.replay.stats import MIN_SEEDS_FOR_CI


def _num(v: Any, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _ci(row: dict[str, Any], metric: str, fmt: str) -> str:
    mean, lo, hi = row[metric], row[f"{metric}_ci_low"], row[f"{metric}_ci_high"]
    if lo is None or (isinstance(lo, float) and math.isnan(lo)):
        return _num(mean, fmt)
    return f"{_num(mean, fmt)} [{_num(lo, fmt)}, {_num(hi, fmt)}]"


def frontier_tables(summary: pa.Table) -> Group:
    """One Table 1 block per budget (budget-free policies, e.g. no_oracle, in every block)."""
    rows = summary.to_pylist()
    free = [r for r in rows if r["budget_pct"] == 0]
    budgets = sorted({r["budget_pct"] for r in rows if r["budget_pct"] > 0})
    blocks = []
    for b in budgets:
        t = Table(title=f"budget {b:g} % of steps", title_justify="left")
        for col in ("Method", "Success Rate [95% CI]", "Budget % (steps)", "Budget % (per ep.)",
                    "Cost-Adj. Return", "Queries / Success", "Final Dist (m)", "Pareto"):
            t.add_column(col, justify="left" if col == "Method" else "right")
        for r in [*free, *sorted((r for r in rows if r["budget_pct"] == b), key=lambda r: r["policy"])]:
            name = r["policy"] if r["causal"] else f"{r['policy']} (not online)"
            t.add_row(name, _ci(r, "success_rate", ".3f"), _num(r["budget_pct_steps"], ".1f"),
                      _num(r["budget_pct_episode"], ".1f"), _num(r["cost_adj_return"], ".1f"),
                      _num(r["queries_per_success"], ".2f"),
                      f"{_num(r['final_dist_median'], '.3f')} ± {_num(r['final_dist_mad'], '.3f')}",
                      "*" if r["pareto"] else "")
        blocks.append(t)
    seeds = min((r["seeds"] for r in rows), default=0)
    note = (f"{seeds} seeds per cell: bootstrap intervals over fewer than {MIN_SEEDS_FOR_CI} seeds are rough."
            if seeds < MIN_SEEDS_FOR_CI else f"{seeds} seeds per cell.")
    return Group(*blocks, note)
