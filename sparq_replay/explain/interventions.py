"""Why Random does well, tested by intervention: pairs of online arms that differ in one thing, where labels go.

Each arm is a set of online runs of the log's config (``online.online_config``: the same setup, budget rule and
cube sequence as ``validate`` and ``frontier --online``, so their runs are shared when laid out in one folder),
learner seeds from the log's seed + 1 on. The arms are the policies of ``querying/interventions.py``, which spend
about the same number of labels and differ only in which steps may get them:

* when in an episode: labels on first attempts only, on the fourth attempt and later only, on any attempt;
* when in training: labels in the first 20 % of the steps, in the last 20 %, or spread over all of them;
* SPARQ's placement: SPARQ, and SPARQ with its queries placed on first attempts only.

Random, always and SPARQ at the same budget are run beside them for reference. Every comparison is a paired
difference by seed of final held-out success (the last evaluation) and of the steadier final (mean of the last
``LAST_K``), through the verdict rule (``stats.judge``, 95 % bootstrap interval over the seeds both arms have).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import altair as alt
import numpy as np
import polars as pl

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import cube_seed_of, safe_name
from sparq_replay.log.reader import open_run
from sparq_replay.online.runs import OnlineRun, online_config, run_online
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.report.writer import Finding
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import judge, mean_ci, paired

LAST_K = 3
COMPARISONS: tuple[tuple[str, str, str], ...] = (
    ("when in an episode", "first-attempts", "late-attempts"),
    ("when in an episode", "first-attempts", "any-attempt"),
    ("when in an episode", "late-attempts", "any-attempt"),
    ("when in training", "front-loaded", "back-loaded"),
    ("when in training", "front-loaded", "any-attempt"),
    ("when in training", "back-loaded", "any-attempt"),
    ("SPARQ's placement", "sparq-first", "sparq"),
    ("reference", "any-attempt", "random"),
)
"""(question, arm, the arm it is judged against)."""
REFERENCE = ("random", "always", "sparq")
ARMS = ("any-attempt", "first-attempts", "late-attempts", "front-loaded", "back-loaded", "sparq-first", *REFERENCE)


def plan_runs(log: ReplayLog, folder: Path, budget_pct: float, seeds: tuple[int, ...],
              arms: tuple[str, ...] = ARMS) -> list[OnlineRun]:
    """Every arm's online runs on the log's cubes, under ``folder/online/log/b<budget>`` (the layout of
    ``validate`` and ``frontier --online``: a folder of either reuses their runs)."""
    cube_seed = cube_seed_of(log.config, log.run.manifest.seed)
    where = Path(folder).resolve() / "online" / "log" / safe_name(f"b{budget_pct:g}")
    return [OnlineRun("log", arm, budget_pct, s, where, online_config(log.config, log.steps, cube_seed, budget_pct, arm, s))
            for arm in arms for s in seeds]


def run_measures(run: OnlineRun) -> JsonObject:
    """A finished run's outcome and where its labels went: final and steadier success, label count, the labels'
    mean attempt index (0-based) and their mean position in training (0 to 1)."""
    return label_measures(run.run_dir, run.policy, run.seed)


def label_measures(run_dir: Path, arm: str, seed: int) -> JsonObject:
    """:func:`run_measures` of the complete run in ``run_dir`` (any study's online run: ``tune`` reads its
    candidates' label placement with it)."""
    handle = open_run(run_dir, require_complete=True)
    evals = sorted((e["step"], e["success_rate"]) for e in handle.read("evals").to_pylist())
    steps = handle.read("steps").select(["step", "t", "queried"]).to_pydict()
    queried = np.asarray(steps["queried"], dtype=bool)
    n = len(queried)
    at = np.asarray(steps["t"])[queried]
    when = np.asarray(steps["step"])[queried] / max(n, 1)
    values = [v for _, v in evals]
    return {"arm": arm, "seed": seed, "evals": evals, "final": values[-1],
            "steady": float(np.mean(values[-LAST_K:])), "labels": int(queried.sum()),
            "label_attempt": float(at.mean()) if len(at) else float("nan"),
            "label_position": float(when.mean()) if len(when) else float("nan")}


def measure(runs: list[OnlineRun]) -> JsonObject:
    """The finding's numbers from finished runs: per arm its outcome and label placement, per comparison the
    paired difference and its verdict on both outcomes."""
    by = {(m["arm"], m["seed"]): m for m in map(run_measures, runs)}
    arms = [a for a in ARMS if any(k[0] == a for k in by)]
    out: dict[str, Any] = {"arms": {}, "comparisons": []}
    for arm in arms:
        ms = [m for (a, _), m in sorted(by.items()) if a == arm]
        out["arms"][arm] = {"seeds": len(ms), **{k: list(mean_ci([m[k] for m in ms])) for k in ("final", "steady")},
                            **{k: float(np.nanmean([m[k] for m in ms])) for k in
                               ("labels", "label_attempt", "label_position")}}
    for question, a, b in COMPARISONS:
        if a not in out["arms"] or b not in out["arms"]:
            continue
        row: dict[str, Any] = {"question": question, "arm": a, "against": b}
        for key in ("final", "steady"):
            side = {arm: {s: m[key] for (x, s), m in by.items() if x == arm} for arm in (a, b)}
            d = paired(side[a], side[b])
            v = judge(*d.interval)
            row[key] = {"diff": v.mean, "low": v.low, "high": v.high, "seeds": d.seeds, "verdict": v.kind}
        out["comparisons"].append(row)
    out["curves"] = [{"arm": m["arm"], "seed": m["seed"], "step": s, "success": v} for m in by.values()
                     for s, v in m["evals"]]
    return out


def replay_view(numbers: dict[str, Any], cells: list[dict[str, Any]]) -> JsonObject:
    """The same comparisons in the replay (``cells``: frontier rows of the arms at the budget, final held-out
    success), labelled as replay estimates: per arm its mean, per comparison the paired difference and verdict."""
    by = {(c["policy"], c["seed"]): c["success_rate"] for c in cells}
    out: dict[str, Any] = {"arms": {}, "comparisons": []}
    for arm in {a for a, _ in by}:
        out["arms"][arm] = list(mean_ci([v for (a, _), v in by.items() if a == arm]))
    for c in numbers["comparisons"]:
        sides = [{s: v for (a, s), v in by.items() if a == arm} for arm in (c["arm"], c["against"])]
        if not sides[0] or not sides[1]:
            continue
        d = paired(*sides)
        v = judge(*d.interval)
        out["comparisons"].append({"arm": c["arm"], "against": c["against"], "diff": v.mean, "low": v.low,
                                   "high": v.high, "seeds": d.seeds, "verdict": v.kind})
    return out


def _sentence(numbers: dict[str, Any], budget_pct: float, steps: int) -> str:
    arms = numbers["arms"]
    seeds = sorted({a["seeds"] for a in arms.values()})
    parts = []
    for c in numbers["comparisons"]:
        f = c["final"]
        v = judge(f["diff"], f["low"], f["high"])
        parts.append(f"{c['arm']} minus {c['against']} ({c['question']}): {v.kind} ({v.numbers}, {f['seeds']} seeds)")
    placed = "; ".join(f"{a} {arms[a]['labels']:.0f} labels at attempt {arms[a]['label_attempt']:.2f}, "
                       f"{100 * arms[a]['label_position']:.0f} % into training" for a in arms)
    replay = numbers.get("replay", {}).get("comparisons", [])
    beside = ("; ".join(f"{r['arm']} minus {r['against']} {judge(r['diff'], r['low'], r['high']).numbers} "
                        f"({r['verdict']})" for r in replay))
    return (f"Online at {budget_pct:g} % of {steps} steps on the log's cubes, {'-'.join(map(str, seeds))} seeds per arm. "
            "Each arm differs from the one it is judged against only in which steps may get labels (final held-out "
            "success, paired by seed): " + "; ".join(parts) + f". Where the labels went (means over seeds): {placed}."
            + (f" The same comparisons in the replay (estimates of online runs, not online runs): {beside}."
               if replay else ""))


def interventions_finding(log: ReplayLog, folder: Path, budget_pct: float, seeds: tuple[int, ...], pool: TaskPool,
                          progress: Callable[[str, int, int], None] | None = None,
                          replay_cells: list[dict[str, Any]] | None = None) -> Finding:
    """Run (or resume) every arm online and state what each intervention does; ``replay_cells`` (the arms' replay
    cells at the budget) add the replay's view, labelled as such."""
    runs = plan_runs(log, folder, budget_pct, seeds)
    run_online(runs, pool, lambda d, t, _r: progress("interventions (online)", d, t) if progress else None)
    numbers = measure(runs)
    if replay_cells:
        numbers["replay"] = replay_view(numbers, replay_cells)
    chart = alt.Chart(pl.DataFrame(numbers["curves"])).mark_line(point=True).encode(
        x=alt.X("step:Q"), y=alt.Y("mean(success):Q", title="held-out success (mean over seeds)",
                                   scale=alt.Scale(domain=[0, 1])),
        color=alt.Color("arm:N")).properties(
        width=520, height=300, title=f"Online, {budget_pct:g} % budget: where the labels go")
    return Finding("interventions", "8. Where the labels go, tested online (interventions)",
                   _sentence(numbers, budget_pct, log.steps), chart, numbers)
