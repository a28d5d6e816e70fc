"""Each finding of the explainer, computed from frontier cells and the log: a sentence, a chart, numbers."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import altair as alt
import numpy as np
import polars as pl

from sparq_replay.explain.measures import allocation, n95, uniformity_index
from sparq_replay.explain.verdicts import placement_verdict, plateau
from sparq_replay.querying.gate import budget_queries
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.report.writer import Finding
from sparq_replay.stats.intervals import MARGIN, by_seed, format_interval, judge, mean_ci


def _ci_text(mean: float, lo: float, hi: float, digits: int = 2) -> str:
    return format_interval(mean, lo, hi, digits=digits, label="95 % CI ")


def _by_seed(rows: list[dict[str, Any]], policy: str, budget_pct: float) -> dict[int, float]:
    return by_seed(rows, "success_rate", policy=policy, budget_pct=budget_pct)


def _efficiency_chart(seeds: list[int], ns: list[int], matrix: np.ndarray, n95: float) -> Any:
    """Success by labels placed at random (seed mean, band from min to max), n95 dashed."""
    data = pl.DataFrame([{"labels": n, "seed": s, "success": float(matrix[i, j])}
                         for i, s in enumerate(seeds) for j, n in enumerate(ns)])
    agg = data.group_by("labels").agg(pl.col("success").mean().alias("mean"), pl.col("success").min().alias("lo"),
                                      pl.col("success").max().alias("hi")).sort("labels")
    x = alt.X("labels:Q", scale=alt.Scale(type="symlog"), title="oracle labels placed at random (symlog)")
    base = alt.Chart(agg).encode(x=x)
    layers: list[Any] = [base.mark_area(opacity=0.2).encode(y="lo:Q", y2="hi:Q"),
                         base.mark_line(point=True).encode(y=alt.Y("mean:Q", title="held-out success",
                                                                   scale=alt.Scale(domain=[0, 1])))]
    if not math.isnan(n95):
        layers.append(alt.Chart(pl.DataFrame({"n95": [n95]})).mark_rule(color="black", strokeDash=[4, 3])
                      .encode(x="n95:Q"))
    return alt.layer(*layers).properties(width=520, height=260, title="Label efficiency (dashed: n95)")


def label_efficiency(rows: list[dict[str, Any]], steps: int, grid_pcts: list[float],
                     requested: tuple[float, ...]) -> tuple[Finding, float]:
    """Success after n labels placed at random, n on a log grid; n95 with a seed-bootstrap CI."""
    seeds = sorted(set(_by_seed(rows, "no_oracle", 0.0)))
    ns = [0, *[budget_queries(b, steps) for b in grid_pcts]]
    matrix = np.array([[_by_seed(rows, "no_oracle", 0.0)[s], *[_by_seed(rows, "random", b)[s] for b in grid_pcts]]
                       for s in seeds])
    sat = n95(ns, matrix)
    flat = plateau(*mean_ci(list(matrix[:, -1] - matrix[:, -2])))
    req = ", ".join(f"{b:g} % = {budget_queries(b, steps)} labels" for b in requested)
    low = min(budget_queries(b, steps) for b in requested)
    if not math.isnan(sat.n95) and sat.n95 > 0 and low >= 3 * sat.n95 and flat.reached:
        tail = (f" The smallest requested budget is {low / sat.n95:.0f}x n95: at those budgets every policy that "
                f"queries at all saturates, so they cannot separate the policies; they separate below n95.")
    elif not math.isnan(sat.n95) and sat.n95 > 0:
        tail = f" The smallest requested budget is {low / sat.n95:.1f}x n95."
    else:
        tail = " Success had not saturated within the grid (n95 undefined)." if math.isnan(sat.n95) else ""
    level = "plateau" if flat.reached else "success at the largest n"
    sentence = (f"With n random labels, success reaches {sat.plateau:.2f} at n = {ns[-1]}; {flat.text(ns[-1])}. "
                f"It reaches 95 % of the {level} at n95 = {_ci_text(sat.n95, sat.n95_ci_low, sat.n95_ci_high, 0)} "
                f"labels ({100 * sat.n95 / steps:.1f} % of this {steps}-step log; {len(seeds)} seeds)"
                f"{'' if flat.reached else ', a lower bound while the curve still rises'}. Requested budgets: "
                f"{req}.{tail}")
    chart = _efficiency_chart(seeds, ns, matrix, sat.n95)
    numbers = {"plateau": sat.plateau, "plateau_reached": flat.reached,
               "last_rise": [flat.rise.mean, flat.rise.low, flat.rise.high], "n95": sat.n95,
               "n95_ci": [sat.n95_ci_low, sat.n95_ci_high], "labels": ns, "seeds": len(seeds)}
    return Finding("label_efficiency", "1. Label efficiency", sentence, chart, numbers), sat.n95


def placement_headroom(rows: list[dict[str, Any]], budgets: list[float], steps: int,
                       ceiling_rows: list[dict[str, Any]] | None = None) -> Finding:
    """hindsight vs random vs sparq vs uncertainty at small budgets; headroom = hindsight - random. ``ceiling_rows``
    (default ``rows``): the cells hindsight and the random it is paired with come from (a logged replay when
    ``rows`` are a chain's, which cannot replay hindsight)."""
    ceiling_rows = rows if ceiling_rows is None else ceiling_rows
    records, parts, numbers = [], [], {}
    for b in budgets:
        for policy in ("hindsight", "random", "sparq", "uncertainty"):
            p = _by_seed(ceiling_rows if policy == "hindsight" else rows, policy, b)
            for s, v in p.items():
                records.append({"labels": budget_queries(b, steps), "policy": policy, "seed": s, "success": v})
        diffs = {}
        for pol in ("hindsight", "sparq", "uncertainty"):
            source = ceiling_rows if pol == "hindsight" else rows
            r, p = _by_seed(source, "random", b), _by_seed(source, pol, b)
            diffs[pol] = [p[s] - r[s] for s in r if s in p]
        ci = {pol: mean_ci(d) for pol, d in diffs.items()}
        verdicts = {pol: judge(*v) for pol, v in ci.items()}
        numbers[f"{b:g}"] = {pol: list(v) for pol, v in ci.items()}
        numbers[f"{b:g}"]["verdicts"] = {pol: v.kind for pol, v in verdicts.items()}
        causal = {pol: verdicts[pol] for pol in ("sparq", "uncertainty")}
        parts.append(f"At {budget_queries(b, steps)} labels ({len(diffs['hindsight'])} seeds): "
                     f"{placement_verdict(verdicts['hindsight'], causal)} ("
                     + "; ".join(verdicts[pol].text(pol, "random") for pol in ("hindsight", "sparq", "uncertainty"))
                     + ")")
    sentence = "In held-out success, paired by seed. " + " ".join(parts) + " (Rule: docs/explain.md, Verdicts.)"
    df = pl.DataFrame(records)
    agg = df.group_by("labels", "policy").agg(pl.col("success").mean().alias("success"))
    chart = alt.Chart(agg).mark_bar().encode(
        x=alt.X("policy:N", title=None), y=alt.Y("success:Q", scale=alt.Scale(domain=[0, 1])),
        color="policy:N", column=alt.Column("labels:O", title="labels")).properties(width=160, height=220,
                                                                                   title="Placement headroom")
    return Finding("placement_headroom", "2. Placement headroom", sentence, chart, numbers)


def query_value(log: ReplayLog, deciles: int = 10, grid: int = 3) -> Finding:
    """Where the logged counterfactual gain lies: by time decile and by workspace region; uniformity indices."""
    ok = ~log.abstained
    reward_gain = log.oracle.reward - log.learner.reward
    success_gain = log.oracle.success.astype(float) - log.learner.success.astype(float)
    decile = np.minimum(np.arange(log.steps) * deciles // log.steps, deciles - 1)
    by_time = [{"decile": d + 1, "reward_gain": float(reward_gain[ok & (decile == d)].mean()),
                "success_gain": float(success_gain[ok & (decile == d)].mean())} for d in range(deciles)]
    gx = np.clip(((log.obs[:, 0] + 1) / 2 * grid).astype(int), 0, grid - 1)
    gy = np.clip(((log.obs[:, 1] + 1) / 2 * grid).astype(int), 0, grid - 1)
    by_region = []
    for i in range(grid):
        for j in range(grid):
            m = ok & (gx == i) & (gy == j)
            by_region.append({"gx": i, "gy": j, "steps": int(m.sum()),
                              "success_gain": float(success_gain[m].mean()) if m.any() else 0.0,
                              "mass": float(np.clip(success_gain[m], 0, None).sum())})
    u_time = uniformity_index([np.clip(success_gain[ok & (decile == d)], 0, None).sum() for d in range(deciles)])
    u_space = uniformity_index([r["mass"] for r in by_region if r["steps"] > 0])
    early, late = by_time[0]["success_gain"], by_time[-1]["success_gain"]
    sentence = (f"A query's value (oracle branch minus learner branch, in success) is spread over training with "
                f"uniformity {u_time:.2f} and over the observed workspace with uniformity {u_space:.2f} "
                f"(1 = even, 0 = all in one bin); it is {early:.2f} in the first tenth of training and {late:.2f} in "
                f"the last. Even value is the condition under which random placement is near-optimal.")
    t = alt.Chart(pl.DataFrame(by_time)).mark_bar().encode(
        x=alt.X("decile:O", title="tenth of training"), y=alt.Y("success_gain:Q", title="mean success gain"))
    r = alt.Chart(pl.DataFrame(by_region)).mark_rect().encode(
        x=alt.X("gx:O", title="observed x (third)"), y=alt.Y("gy:O", title="observed y (third)", sort="descending"),
        color=alt.Color("success_gain:Q", title="success gain"), tooltip=["steps", "success_gain"])
    chart = alt.hconcat(t.properties(width=300, height=220), r.properties(width=220, height=220)).properties(
        title="Where the value of a query lies")
    return Finding("query_value", "3. Where the value of a query lies", sentence, chart,
                   {"uniformity_time": u_time, "uniformity_space": u_space, "by_time": by_time, "by_region": by_region})


def sparq_anatomy(queries: list[dict[str, Any]], log: ReplayLog, budget_pct: float) -> Finding:
    """SPARQ's triggers by reason, when they fire, how they relate to the step's gain, how the budget goes."""
    q = [r for r in queries if r["policy"] == "sparq" and r["budget_pct"] == budget_pct]
    seeds = sorted({r["seed"] for r in q})
    gain = np.nan_to_num(log.oracle.success.astype(float) - log.learner.success.astype(float))
    reasons = Counter(r["reason"] for r in q)
    total = max(1, sum(reasons.values()))
    corr, spent_half = [], []
    for s in seeds:
        steps = np.array(sorted(r["step"] for r in q if r["seed"] == s))
        mask = np.zeros(log.steps)
        mask[steps] = 1
        corr.append(float(np.corrcoef(mask, gain)[0, 1]) if 0 < len(steps) < log.steps and gain.std() > 0 else math.nan)
        spent_half.append(100.0 * steps[len(steps) // 2] / log.steps if len(steps) else math.nan)
    queried_gain = float(np.mean([gain[r["step"]] for r in q])) if q else math.nan
    c = mean_ci(corr)
    per_seed = total / max(1, len(seeds))
    sentence = (f"SPARQ at {budget_pct:g} %: {100 * reasons.get('stagnation', 0) / total:.0f} % of its {per_seed:.0f} "
                f"queries per seed fire on stagnation and {100 * reasons.get('worsening', 0) / total:.0f} % on worsening; "
                f"the mean success gain at its queried steps is {queried_gain:.3f} against {gain.mean():.3f} over all steps "
                f"(correlation of querying with gain {_ci_text(*c, 3)}); half its budget is spent by "
                f"{np.nanmean(spent_half):.0f} % of training.")
    rows = [{"step": r["step"], "reason": r["reason"] or "other", "seed": r["seed"]} for r in q]
    chart = alt.Chart(pl.DataFrame(rows) if rows else pl.DataFrame({"step": [], "reason": []})).mark_bar().encode(
        x=alt.X("step:Q", bin=alt.Bin(maxbins=30), title="step"), y=alt.Y("count():Q", title="queries (all seeds)"),
        color="reason:N").properties(width=520, height=220, title=f"SPARQ triggers at {budget_pct:g} %")
    return Finding("sparq_anatomy", "4. Anatomy of the SPARQ gate", sentence, chart,
                   {"reasons": dict(reasons), "queried_gain": queried_gain, "all_gain": float(gain.mean()),
                    "correlation": list(c), "half_budget_pct_of_training": float(np.nanmean(spent_half))})


def temporal_allocation(queries: list[dict[str, Any]], steps: int, budget_pct: float, window: int) -> Finding:
    """Per policy: queries per window, Fano factor, largest burst, longest gap (mean over seeds)."""
    out, series = {}, []
    for policy in ("random", "sparq", "uncertainty", "always"):
        per_seed = {}
        for r in queries:
            if r["policy"] == policy and r["budget_pct"] == budget_pct:
                per_seed.setdefault(r["seed"], []).append(r["step"])
        if not per_seed:
            continue
        allocs = [allocation(v, steps, window) for v in per_seed.values()]
        out[policy] = {"fano": mean_ci([a.fano for a in allocs]), "burst": mean_ci([a.largest_burst for a in allocs]),
                       "gap": mean_ci([a.longest_gap for a in allocs])}
        first = sorted(per_seed)[0]
        counts = np.bincount(np.asarray(per_seed[first]) // window, minlength=math.ceil(steps / window))
        series += [{"policy": policy, "window_start": int(i * window), "queries": int(c)} for i, c in enumerate(counts)]
    parts = [f"{p}: Fano {_ci_text(*v['fano'])}, largest burst {v['burst'][0]:.0f} in {window} steps, longest gap "
             f"{v['gap'][0]:.0f} steps" for p, v in out.items()]
    smoother = ""
    if "random" in out and "sparq" in out:
        smoother = (" SPARQ is smoother than Random here (lower Fano)." if out["sparq"]["fano"][0] < out["random"]["fano"][0]
                    else " SPARQ is not smoother than Random here (Fano at least as high), contrary to the paper's claim.")
    sentence = f"At {budget_pct:g} %, " + "; ".join(parts) + "." + smoother
    chart = alt.Chart(pl.DataFrame(series)).mark_line().encode(
        x=alt.X("window_start:Q", title="step"), y=alt.Y("queries:Q", title=f"queries per {window} steps"),
        color="policy:N").properties(width=520, height=220, title=f"Temporal allocation at {budget_pct:g} % (first seed)")
    numbers = {p: {k: list(v) for k, v in d.items()} for p, d in out.items()}
    return Finding("temporal_allocation", "5. Temporal allocation", sentence, chart, numbers)


def drops_by_seed(curves: list[dict[str, Any]], budget_pct: float) -> dict[str, dict[int, float]]:
    """policy -> seed -> the drop from the cell's best held-out evaluation to its last, at ``budget``."""
    per: dict[tuple[str, int], list[tuple[int, float]]] = {}
    for c in curves:
        if c["budget_pct"] == budget_pct:
            per.setdefault((c["policy"], int(c["seed"])), []).append((c["step"], c["success_rate"]))
    out: dict[str, dict[int, float]] = {}
    for (policy, seed), curve in per.items():
        out.setdefault(policy, {})[seed] = max(v for _, v in curve) - max(curve)[1]
    return out


def _cells_at(curves: list[dict[str, Any]], queries: list[dict[str, Any]],
              budget_pct: float) -> dict[tuple[str, int], dict[str, Any]]:
    """Each cell at the budget, by (policy, seed): its curve as (step, success) and its queried steps."""
    per_cell: dict[tuple[str, int], dict[str, Any]] = {}
    for c in curves:
        if c["budget_pct"] == budget_pct:
            per_cell.setdefault((c["policy"], c["seed"]), {"curve": [], "queries": []})["curve"].append(
                (c["step"], c["success_rate"]))
    for q in queries:
        if q["budget_pct"] == budget_pct and (q["policy"], q["seed"]) in per_cell:
            per_cell[(q["policy"], q["seed"])]["queries"].append(q["step"])
    return per_cell


def forgetting(curves: list[dict[str, Any]], queries: list[dict[str, Any]], steps: int, budget_pct: float) -> Finding:
    """Held-out success after the labels stop: per cell, the drop from its best evaluation to its last, and the
    steps between its last label and its last evaluation; per policy, the seed means with intervals, and the
    paired difference of each policy's drop from random's (by the verdict rule)."""
    per_cell = _cells_at(curves, queries, budget_pct)
    points, drops, since = [], drops_by_seed(curves, budget_pct), {}
    for (policy, seed), cell in per_cell.items():
        curve = sorted(cell["curve"])
        last = max(cell["queries"]) if cell["queries"] else -1
        since.setdefault(policy, []).append(100.0 * (curve[-1][0] - last - 1) / steps)
        points += [{"policy": policy, "seed": seed, "since_last_label": s - last - 1, "success": v}
                   for s, v in curve if s > last]
    parts, numbers = [], {}
    for policy in sorted(drops):
        d = mean_ci(list(drops[policy].values()))
        numbers[policy] = {"drop": list(d), "since_last_label_pct": float(np.mean(since[policy])),
                           "seeds": len(drops[policy])}
        text = (f"{policy} (last label {100 - np.mean(since[policy]):.0f} % into training) falls "
                f"{_ci_text(*d)} from its best evaluation to its last")
        if policy != "random" and "random" in drops:
            paired = [drops[policy][s] - drops["random"][s] for s in drops[policy] if s in drops["random"]]
            v = judge(*mean_ci(paired))
            numbers[policy]["drop_minus_random"] = [v.mean, v.low, v.high]
            words = v.direction("a fall larger than random's", "a fall smaller than random's",
                                f"a fall within {MARGIN:g} of random's", "a fall not told apart from random's")
            text += f", {words} (paired difference {v.numbers})"
        parts.append(text)
    sentence = (f"Forgetting at {budget_pct:g} % of the log ({len(next(iter(drops.values()), {}))} seeds; a cell's "
                f"drop is its best of {len(next(iter(per_cell.values()))['curve']) if per_cell else 0} evaluations "
                f"minus its last, which noise alone makes positive): " + "; ".join(parts) + ". A policy whose labels "
                "stop early is judged after the longest unlabelled stretch, which favours policies that spread "
                "their labels to the end.")
    chart = alt.Chart(pl.DataFrame(points) if points else pl.DataFrame({"since_last_label": [], "success": [],
                                                                        "policy": []})).mark_line(point=True).encode(
        x=alt.X("since_last_label:Q", title="steps since the cell's last label"),
        y=alt.Y("mean(success):Q", title="held-out success (mean over seeds)", scale=alt.Scale(domain=[0, 1])),
        color="policy:N").properties(width=520, height=240, title=f"Success after the labels stop ({budget_pct:g} %)")
    return Finding("forgetting", "6. Forgetting after the labels stop", sentence, chart, numbers)
