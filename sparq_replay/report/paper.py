"""The paper's Table 1 from online runs (or from replay cells), beside the published numbers."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.db import read_sql
from sparq_replay.errors import InputError
from sparq_replay.rows import Row
from sparq_replay.stats.intervals import BASELINE, WILSON, grouped, summary_interval
from sparq_replay.stats.metrics import budget_metrics

#: Table 1 of the paper (50k steps, one seed): success, budget %, cost-adjusted return, queries/success, dist.
PUBLISHED: dict[str, tuple[float, float, float, float, float]] = {
    "always": (1.000, 26.6, 198.4, 1.33, 0.001),
    "no_oracle": (0.610, 0.0, 91.1, 0.00, 0.002),
    "random": (1.000, 12.6, 196.6, 0.63, 0.003),
    "sparq": (1.000, 13.2, 192.4, 0.66, 0.002),
}
COLUMNS = ("success_rate", "budget_pct_episode", "cost_adj_return", "queries_per_success", "final_dist_median")


def online_runs(con: duckdb.DuckDBPyConnection, run_ids: tuple[str, ...] | None = None) -> list[Row]:
    """One row per complete online run with Table 1's metrics (``analysis/table1.sql`` + :mod:`metrics`); only
    ``run_ids`` if given (one :class:`~sparq_replay.report.cohorts.Cohort`)."""
    rel = con.execute(read_sql("table1"))
    names = [d[0] for d in rel.description]
    out = []
    for values in rel.fetchall():
        r = dict(zip(names, values, strict=True))
        if run_ids is not None and r["run_id"] not in run_ids:
            continue
        costs = budget_metrics(r["total_reward"], r["queries"], r["successes"], r["episodes"], r["steps"],
                               r["max_attempts"], r["query_cost"])
        out.append({**r, **dataclasses.asdict(costs)})
    return out


def summarise_online(rows: list[dict[str, Any]]) -> pa.Table:
    """Mean and 95 % interval over seeds (Wilson for success rates, t otherwise:
    :func:`~sparq_replay.stats.intervals.summary_interval`), per policy (the rows of one cohort: runs that differ in
    seed only),
    and rliable's interquartile mean of final success and probability of beating random (:mod:`aggregate`)."""
    out = []
    groups = grouped([{k: v for k, v in r.items() if k != "config_json"} for r in rows], ("policy",))
    finals = {policy: [r["success_rate"] for r in runs] for (policy,), runs in groups}
    for (policy,), runs in groups:
        s: dict[str, Any] = {"policy": policy, "seeds": len(runs), "steps": runs[0]["steps"]}
        for m in (*COLUMNS, "final_dist_mad", "budget_pct_steps"):
            s[m], s[f"{m}_ci_low"], s[f"{m}_ci_high"] = summary_interval(m, [r[m] for r in runs])
        s["ci_method"] = WILSON  # of success (the other columns: t)
        s.update(rliable_columns(finals[policy], finals.get(BASELINE) if policy != BASELINE else None))
        out.append(s)
    return pa.Table.from_pylist(out)


def rliable_columns(finals: list[float], baseline: list[float] | None) -> dict[str, float]:
    """``success_iqm`` with its interval and, against a baseline's runs, ``p_beats_baseline`` with its interval."""
    from sparq_replay.stats.aggregate import iqm, probability_of_improvement

    out: dict[str, float] = dict(zip(("success_iqm", "success_iqm_ci_low", "success_iqm_ci_high"), iqm(finals),
                                     strict=True))
    nan = float("nan")
    p = probability_of_improvement(finals, baseline) if baseline else (nan, nan, nan)
    out.update(zip(("p_beats_baseline", "p_beats_baseline_ci_low", "p_beats_baseline_ci_high"), p, strict=True))
    return out


def frontier_for_table(folder: Path) -> pa.Table:
    """A frontier's summary with one labelled row per (policy, budget), for :func:`~sparq_replay.report.tables.paper_table`;
    the label names the budget as the replay means it (a share of the log's steps)."""
    path = Path(folder) / "summary.parquet"
    if not path.exists():
        raise InputError(f"{folder} holds no summary.parquet (run sparq-replay frontier first)")
    rows = []
    for r in pq.read_table(path).to_pylist():
        label = r["policy"] if r["budget_pct"] == 0 else f"{r['policy']} @ {r['budget_pct']:g} % of steps"
        rows.append({**r, "label": label + ("" if r["causal"] else " (not online)")})
    return pa.Table.from_pylist(rows)
