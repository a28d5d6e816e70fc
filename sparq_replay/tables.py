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


def paper_table(summary: pa.Table, title: str) -> Group:
    """Our Table 1 (mean [95 % CI] over seeds) beside the paper's published numbers."""
    from sparq_replay.paper import PUBLISHED

    t = Table(title=title, title_justify="left")
    for col in ("Method", "Success Rate", "paper", "Budget %", "paper", "Cost-Adj. Return", "paper",
                "Queries / Success", "paper", "Final Dist (m)", "paper", "seeds"):
        t.add_column(col, justify="left" if col == "Method" else "right")
    for r in summary.to_pylist():
        label = r.get("label") or r["policy"]
        pub = PUBLISHED.get(r["policy"])
        p = [f"{pub[0]:.3f}", f"{pub[1]:.1f}%", f"{pub[2]:.1f}", f"{pub[3]:.2f}", f"{pub[4]:.3f}"] if pub else ["-"] * 5
        t.add_row(label, _ci(r, "success_rate", ".3f"), p[0], _num(r["budget_pct_episode"], ".1f") + "%", p[1],
                  _num(r["cost_adj_return"], ".1f"), p[2], _num(r["queries_per_success"], ".2f"), p[3],
                  f"{_num(r['final_dist_median'], '.3f')} ± {_num(r['final_dist_mad'], '.3f')}", p[4], str(r["seeds"]))
    seeds = min((r["seeds"] for r in summary.to_pylist()), default=0)
    note = ("Paper: 50,000 steps, one seed, mean ± std. Ours: mean [95 % bootstrap CI] over seeds; Budget % = "
            "queries per episode / 5; Cost-Adj. Return per 100 training episodes (scale differs from the paper's).")
    if seeds < MIN_SEEDS_FOR_CI:
        note += f" {seeds} seed(s): intervals are rough or absent."
    return Group(t, note)
