"""The validation report: findings with their numbers and charts (HTML that opens offline, Markdown, PNG/SVG),
and the tables as Markdown."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import altair as alt
import numpy as np
import polars as pl

from sparq_replay.log.atomic import write_text
from sparq_replay.report.writer import Finding, write_report
from sparq_replay.stats.intervals import format_interval, format_number
from sparq_replay.stats.outcomes import Outcome
from sparq_replay.validate.analysis import OUTCOMES
from sparq_replay.validate.plan import ValidationPlan

CUBE_WORDS = {"log": "on the log's cubes (like with like)", "fresh": "on fresh cubes (what a user predicts)"}


def scatter(comparison: Sequence[dict[str, Any]], replay: str, cubes: str) -> alt.LayerChart:
    """Replay mean against online mean per (policy, budget), with both intervals and the identity line."""
    df = pl.DataFrame([r for r in comparison if r["replay"] == replay and r["cubes"] == cubes
                       and r["outcome"] == Outcome.FINAL]).with_columns(pl.format("{} %", pl.col("budget_pct")).alias("budget"))
    scale = alt.Scale(domain=[0, 1])
    identity = alt.Chart(pl.DataFrame({"a": [0.0, 1.0]})).mark_line(color="gray", strokeDash=[4, 4]).encode(
        x=alt.X("a:Q", scale=scale, title="online held-out success (mean over seeds)"),
        y=alt.Y("a:Q", scale=scale, title="replay held-out success"))
    base = alt.Chart(df).encode(color=alt.Color("policy:N"))
    points = base.mark_point(filled=True, size=90).encode(
        x=alt.X("online:Q", scale=scale), y=alt.Y("replay_mean:Q", scale=scale), shape=alt.Shape("budget:N"),
        tooltip=["policy", "budget_pct", "online", "replay_mean", "diff", "diff_ci_low", "diff_ci_high", "verdict"])
    xbars = base.mark_rule().encode(x="online_ci_low:Q", x2="online_ci_high:Q", y="replay_mean:Q")
    ybars = base.mark_rule().encode(y="replay_ci_low:Q", y2="replay_ci_high:Q", x="online:Q")
    return alt.layer(identity, xbars, ybars, points).properties(
        width=300, height=300, title=f"replay '{replay}' against online runs {cubes} cubes")


def curves_chart(curves: Sequence[dict[str, Any]]) -> alt.FacetChart:
    """Mean held-out success over seeds against steps, online and replay, per policy and budget."""
    df = pl.DataFrame([{k: c[k] for k in ("source", "policy", "budget_pct", "seed", "step", "success_rate")}
                       for c in curves])
    mean = df.group_by(["source", "policy", "budget_pct", "step"]).agg(pl.col("success_rate").mean()).sort("step")
    return alt.Chart(mean).mark_line(point=True).encode(
        x=alt.X("step:Q", title="steps"), y=alt.Y("success_rate:Q", title="held-out success", scale=alt.Scale(domain=[0, 1])),
        color=alt.Color("source:N"), tooltip=["source", "policy", "budget_pct", "step", "success_rate"],
    ).properties(width=220, height=160).facet(row=alt.Row("policy:N"), column=alt.Column("budget_pct:Q", title="budget %"))


def decomposition_chart(parts: Sequence[dict[str, Any]]) -> alt.FacetChart:
    """Each source's share of the logged replay's error, with its interval, per policy and budget."""
    df = pl.DataFrame([p for p in parts if p["outcome"] == Outcome.FINAL])
    base = alt.Chart().encode(x=alt.X("part:N", title=None, sort=["total", "actions", "progress", "states",
                                                                  "cube sequence"]))
    bars = base.mark_bar().encode(y=alt.Y("diff:Q", title="paired difference in held-out success"),
                                  color=alt.Color("part:N", legend=None))
    rules = base.mark_rule().encode(y="diff_ci_low:Q", y2="diff_ci_high:Q")
    return alt.layer(bars, rules, data=df).properties(width=200, height=160).facet(
        row=alt.Row("policy:N"), column=alt.Column("budget_pct:Q", title="budget %"))


def _bias_finding(comparison: Sequence[dict[str, Any]], rank_rows: Sequence[dict[str, Any]], replay: str,
                  cubes: str, outcome: str) -> Finding:
    rs = [r for r in comparison if r["replay"] == replay and r["cubes"] == cubes and r["outcome"] == outcome]
    counts = {v: sum(r["verdict"] == v for r in rs) for v in ("optimistic", "agrees", "pessimistic")}
    diffs = [r["diff"] for r in rs if not math.isnan(r["diff"])]
    rk = [r for r in rank_rows if r["replay"] == replay and r["cubes"] == cubes and r["outcome"] == outcome]
    taus = ", ".join(f"{r['budget_pct']:g} %: tau {format_number(r['kendall_tau'], signed=True)}" for r in rk)
    seeds = sorted({r["paired_seeds"] for r in rs})
    worst = max(rs, key=lambda r: abs(r["diff"]) if not math.isnan(r["diff"]) else -1.0)
    sentence = (f"Replay '{replay}' against online runs {CUBE_WORDS[cubes]}, {outcome} outcome: optimistic in "
                f"{counts['optimistic']}, agreeing in {counts['agrees']} and pessimistic in {counts['pessimistic']} of "
                f"{len(rs)} (policy, budget) pairs; mean paired difference {format_number(float(np.mean(diffs)), signed=True)} "
                f"(largest {worst['policy']} at {worst['budget_pct']:g} %: "
                f"{format_interval(worst['diff'], worst['diff_ci_low'], worst['diff_ci_high'], signed=True)}); "
                f"rank agreement {taus}; the same best policy "
                f"at {sum(r['same_best'] for r in rk)} of {len(rk)} budgets ({', '.join(map(str, seeds))} seeds a "
                f"side).")
    return Finding(f"bias-{replay}-{cubes}-{outcome}", f"Replay '{replay}' vs online, {cubes} cubes ({outcome})",
                   sentence, scatter(comparison, replay, cubes) if outcome == Outcome.FINAL else None,
                   {"counts": counts, "mean_diff": float(np.mean(diffs)) if diffs else math.nan})


def _steady_finding(rows: Sequence[dict[str, Any]], comparison: Sequence[dict[str, Any]], last_k: int) -> Finding:
    parts = []
    for source in sorted({r["source"] for r in rows}):
        sds = {}
        for o in OUTCOMES:
            groups: dict[tuple[str, float], list[float]] = {}
            for r in rows:
                if r["source"] == source:
                    groups.setdefault((r["policy"], r["budget_pct"]), []).append(r[o])
            sds[o] = float(np.mean([np.std(v, ddof=1) for v in groups.values() if len(v) > 1] or [math.nan]))
        parts.append(f"{source} {format_number(sds['final'])} -> {format_number(sds['steady'])}")
    width = {o: float(np.nanmean([r["diff_ci_high"] - r["diff_ci_low"] for r in comparison if r["outcome"] == o]))
             for o in OUTCOMES}
    sentence = (f"Between-seed standard deviation of held-out success, final evaluation -> mean of the last {last_k} "
                f"evaluations (mean over (policy, budget) pairs): {'; '.join(parts)}. The paired difference's "
                f"interval is {format_number(width['final'])} wide on the final outcome and "
                f"{format_number(width['steady'])} on the steady "
                "one (mean width). The final outcome is the paper's; the steady one is the same policy's level late "
                "in training, less moved by one evaluation's swing.")
    return Finding("steady", "A steadier outcome", sentence, None, {"ci_width": width})


def _decomposition_finding(parts: Sequence[dict[str, Any]]) -> Finding:
    final = [p for p in parts if p["outcome"] == Outcome.FINAL]
    names = [n for n in ("total", "actions", "progress", "states", "cube sequence") if any(p["part"] == n for p in final)]
    means = {n: float(np.nanmean([p["diff"] for p in final if p["part"] == n])) for n in names}
    sentence = ("The logged replay's error on the log's cubes, split by source (final outcome, mean over (policy, "
                "budget) pairs): " + "; ".join(f"{n} {format_number(means[n], signed=True)}" for n in names)
                + ". 'actions' is the unqueried steps' logged actions against the cell's own, 'progress' SPARQ's "
                "statistics of the logged stream against its own, 'states' what the own-proposal replay still takes "
                "from the log, 'cube sequence' the log's cubes against fresh ones (not a replay error).")
    return Finding("decomposition", "Where the error comes from", sentence, decomposition_chart(parts),
                   {"means": means})


def _tables_md(comparison: Sequence[dict[str, Any]], rank_rows: Sequence[dict[str, Any]],
               parts: Sequence[dict[str, Any]]) -> str:
    lines = ["# Validation tables\n", "## Replay against online runs\n",
             "| replay | cubes | outcome | policy | budget % | online [CI] | replay [CI] | replay - online [CI] | "
             "verdict | seeds |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in comparison:
        lines.append(f"| {r['replay']} | {r['cubes']} | {r['outcome']} | {r['policy']} | {r['budget_pct']:g} | "
                     f"{format_interval(r['online'], r['online_ci_low'], r['online_ci_high'])} | "
                     f"{format_interval(r['replay_mean'], r['replay_ci_low'], r['replay_ci_high'])} | "
                     f"{format_interval(r['diff'], r['diff_ci_low'], r['diff_ci_high'], signed=True)} | "
                     f"{r['verdict']} | {r['paired_seeds']} |")
    lines += ["\n## Rank agreement\n", "| replay | cubes | outcome | budget % | Kendall tau | online order | "
              "replay order |", "|---|---|---|---|---|---|---|"]
    for r in rank_rows:
        lines.append(f"| {r['replay']} | {r['cubes']} | {r['outcome']} | {r['budget_pct']:g} | "
                     f"{format_number(r['kendall_tau'], signed=True)} | {r['order_online']} | {r['order_replay']} |")
    lines += ["\n## Decomposition\n", "| outcome | policy | budget % | part | difference [CI] | seeds |",
              "|---|---|---|---|---|---|"]
    for p in parts:
        lines.append(f"| {p['outcome']} | {p['policy']} | {p['budget_pct']:g} | {p['part']} | "
                     f"{format_interval(p['diff'], p['diff_ci_low'], p['diff_ci_high'], signed=True)} | "
                     f"{p['paired_seeds']} |")
    return "\n".join(lines) + "\n"


def write_validation_report(folder: Path, plan: ValidationPlan, rows: Sequence[dict[str, Any]],
                            curves: Sequence[dict[str, Any]], comparison: Sequence[dict[str, Any]],
                            rank_rows: Sequence[dict[str, Any]], parts: Sequence[dict[str, Any]]) -> dict[str, Path]:
    """report.html/.md with the findings and charts, and tables.md."""
    findings = [_bias_finding(comparison, rank_rows, r, c, o) for r in plan.replays for c in plan.cubes
                for o in OUTCOMES]
    findings.append(_steady_finding(rows, comparison, plan.last_k))
    if parts:
        findings.append(_decomposition_finding(parts))
    findings.append(Finding("curves", "Learning curves, online and replay", "Mean held-out success over seeds at "
                            "each evaluation, per policy and budget.", curves_chart(curves)))
    preamble = (f"Log {plan.log_run_id}; policies {', '.join(plan.policies)}; budgets "
                f"{', '.join(f'{b:g} %' for b in plan.budgets)}; seeds {', '.join(map(str, plan.seeds))}; SPARQ "
                f"tuning '{plan.sparq_tuning}'. Every difference is replay minus online, paired by learner seed, with "
                "a 95 % bootstrap interval. Tables: tables.md.")
    paths = write_report(findings, folder, "Is the frontier true? Replay against online runs", preamble)
    write_text(folder / "tables.md", _tables_md(comparison, rank_rows, parts))
    paths["tables"] = folder / "tables.md"
    return paths
