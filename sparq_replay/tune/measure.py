"""What a tuning study found, and whether its screen was worth it: the tables and the summary.

* per candidate: its replay score (an estimate of a replay), and for the confirmed ones the online score over
  seeds with its t interval, the paired difference with random and with the paper's settings, each judged by
  ``stats.judge``, and where the pruner stopped it;
* the screen: Spearman's rho between replay and online scores over the candidates with both (bootstrap interval
  over candidates), the regret of the replay's top-1 and top-k picks against the online best;
* the costs: replay cells and their core-seconds, online runs and steps, what the pruner saved, and (when every
  candidate ran online to the end) the steps an online-only successive halving over the same candidates spends
  to reach its pick.

The best candidate is chosen after looking at the online scores: its difference with random is the maximum of
several and is biased upward (the winner's curse), so its verdict is **exploratory** until new seeds confirm it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.log.atomic import write_text
from sparq_replay.log.integrity import FolderRecords
from sparq_replay.log.reader import open_run
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.rows import JsonObject, Row
from sparq_replay.stats.correlation import rank_correlation
from sparq_replay.stats.intervals import Interval, judge, t_interval
from sparq_replay.tune.confirm import Arm, arm_value, outcome_of, references, run_state, runs_of, simulate_halving
from sparq_replay.tune.plan import TunePlan
from sparq_replay.tune.prior_halving import STAND_IN_LEVEL, simulate_prior_halving
from sparq_replay.tune.screen import cell_store, cells_of, reference_cells, replay_score
from sparq_replay.tune.space import Param
from sparq_replay.tune.study import Candidate, Reached, run_tune

SUMMARY = "tune-summary.json"
REGRET_K = 4


#: Fewer paired seeds than this and no verdict is read: a t interval on two differences has one degree of freedom,
#: and two equal differences (common: success is a share of 50 cubes) give it zero width.
MIN_VERDICT_SEEDS = 3


def _paired(a: dict[int, float], b: dict[int, float]) -> dict[str, Any]:
    seeds = sorted(set(a) & set(b))
    v = judge(*t_interval([a[s] - b[s] for s in seeds]))
    kind = v.kind if len(seeds) >= MIN_VERDICT_SEEDS else "too few seeds"
    return {"diff": v.mean, "low": v.low, "high": v.high, "verdict": kind, "seeds": len(seeds)}


def _complete(plan: TunePlan, log: ReplayLog, folder: Path, arm: Arm) -> bool:
    return all(run_state(r)["status"] == "complete" for r in runs_of(plan, log, folder, arm))


def _steps_and_seconds(plan: TunePlan, log: ReplayLog, folder: Path, arm: Arm) -> tuple[int, float]:
    steps, seconds = 0, 0.0
    for r in runs_of(plan, log, folder, arm):
        handle = open_run(r.run_dir)
        steps += handle.manifest.steps_done
        wall = handle.read("steps").column("wall_time").to_pylist()
        seconds += max(wall, default=0.0)
    return steps, seconds


def arm_rows(plan: TunePlan, log: ReplayLog, folder: Path, reached: Reached,
             candidates: list[Candidate]) -> list[Row]:
    """One row per candidate (and the two references): settings, replay score, online score and verdicts."""
    cache = cell_store(folder)
    arms: dict[int, Arm] = {**reached.arms, **{a.candidate: a for a in references(plan)}}
    per_seed = {n: arm_value(runs_of(plan, log, folder, a), plan.outcome)[1] for n, a in arms.items()}
    random, paper = per_seed[-1], per_seed[-2]
    rows = []
    screened = plan.screen.by_replay
    entries = [(c.number, c.params, c.replay) for c in candidates]
    entries += [(a.candidate, {}, replay_score(cache, cells_of(plan, a.policy, ()), plan) if screened else None)
                for a in references(plan)]
    for number, params, replay in entries:
        row: dict[str, Any] = {"candidate": number, "label": {-1: "random", -2: "paper"}.get(number, f"c{number}"),
                               "settings": json.dumps(params, sort_keys=True), **{f"p_{k}": v for k, v in params.items()},
                               "replay": math.nan, "replay_low": math.nan, "replay_high": math.nan, **(replay or {}),
                               "confirmed": number in arms, "pruned_at": reached.pruned_at.get(number, 0),
                               "checked": number in reached.checked}
        if number in arms:
            steps, seconds = _steps_and_seconds(plan, log, folder, arms[number])
            done = _complete(plan, log, folder, arms[number])
            mean, low, high = t_interval(list(per_seed[number].values())) if done else (math.nan,) * 3
            row.update({"online": mean, "online_low": low, "online_high": high, "online_complete": done,
                        "online_steps": steps, "online_seconds": seconds})
            if done and number != -1:
                for name, ref in (("vs_random", random), ("vs_paper", paper)):
                    if number != -2 or name == "vs_random":
                        row.update({f"{name}_{k}": v for k, v in _paired(per_seed[number], ref).items()})
        rows.append(row)
    return rows


def _curves(plan: TunePlan, log: ReplayLog, folder: Path, arm: Arm, stops: list[int]) -> list[float]:
    """A complete arm's value at every rung (the evaluations up to it) and at the end."""
    runs = runs_of(plan, log, folder, arm)
    evals = {r.seed: run_state(r)["evals"] for r in runs}
    out = []
    for stop in stops:
        vals = [outcome_of([e for e in ev if stop is None or e["step"] <= stop], plan.outcome) for ev in evals.values()]
        out.append(float(np.mean(vals)))
    return out


def summarise_study(plan: TunePlan, log: ReplayLog, folder: Path, reached: Reached,
                    rows: list[dict[str, Any]]) -> JsonObject:
    """The measurement: rho, regret, costs, the best candidate and the pruner's savings (tune-summary.json)."""
    cands = [r for r in rows if r["candidate"] >= 0]
    scored = [r for r in cands if r.get("online_complete")]
    corr = rank_correlation([r["replay"] for r in scored], [r["online"] for r in scored])
    best = max(scored, key=lambda r: (r["online"], -r["candidate"])) if scored else None
    out: dict[str, Any] = {"plan": plan.settings(), "candidates": len(cands), "confirmed": len(reached.arms),
                           "rho": corr.rho, "rho_low": corr.low, "rho_high": corr.high, "rho_points": corr.points,
                           "screen_ranks": screen_ranks(corr.low, corr.high)}
    if plan.screen.by_replay and scored and best:
        out.update(_regret(cands, best, min(REGRET_K, len(reached.arms))))
    if best:
        out["best"] = {k: best.get(k) for k in ("candidate", "settings", "replay", "online", "online_low",
                                                  "online_high", "vs_random_diff", "vs_random_low", "vs_random_high",
                                                  "vs_random_verdict", "vs_paper_diff", "vs_paper_low",
                                                  "vs_paper_high", "vs_paper_verdict")}
        out["best"]["exploratory"] = True
    out["cost"] = _cost(plan, log, folder, reached, rows)
    checked = [r for r in rows if r["checked"] and r.get("online_complete")]
    if checked and best:
        out["pruned_checked"] = [{"candidate": r["candidate"], "online": r["online"], "pruned_at": r["pruned_at"],
                                  "would_have_won": r["online"] >= best["online"]} for r in checked]
    all_done = [r for r in cands if r.get("online_complete")]
    if len(all_done) == len(cands) and len(cands) > 1:
        stops = [*sorted({max(1, round(log.steps * f)) for f in plan.rungs}), log.steps]
        curves = {r["candidate"]: _curves(plan, log, folder, reached.arms[r["candidate"]], stops) for r in all_done}
        pick, spent = simulate_halving(curves, plan.reduction, stops, plan.online_seeds)
        out["online_only_halving"] = {"pick": pick, "steps": spent, "pick_online": curves[pick][-1],
                                      "steps_all_to_the_end": len(cands) * plan.online_seeds * log.steps}
        if plan.screen.by_replay:
            out["screened_halving"] = screened_halving(cands, curves, plan, stops, out)
            out["prior_halving"] = prior_halving(cands, curves, plan, stops)
    return out


def _regret(cands: list[dict[str, Any]], best: dict[str, Any], k: int) -> dict[str, Any]:
    """The online success the replay's top-1 and top-``k`` picks give up against the online best."""
    by_replay = sorted(cands, key=lambda r: (-r["replay"], r["candidate"]))
    top1 = by_replay[0]
    topk = [r for r in by_replay[:k] if r.get("online_complete")]
    return {"regret_top1": best["online"] - top1["online"] if top1.get("online_complete") else math.nan,
            "regret_topk": best["online"] - max(r["online"] for r in topk) if topk else math.nan,
            "regret_k": k, "replay_pick": top1["candidate"]}


def _cost(plan: TunePlan, log: ReplayLog, folder: Path, reached: Reached,
          rows: list[dict[str, Any]]) -> dict[str, Any]:
    """What the study spent: replay cells and their core-seconds, online runs, steps and core-seconds, and the
    steps the pruner saved."""
    cands = [r for r in rows if r["candidate"] >= 0]
    cells = cell_store(folder)
    specs = reference_cells(plan) + [s for r in cands for s in cells_of(plan, plan.policy, _settings(r))]
    finished = [cells.row(s) for s in dict.fromkeys(specs) if cells.finished(s)]
    online = [r for r in rows if r["confirmed"]]
    n_runs = len(online) * plan.online_seeds
    # Steps the pruned candidates' runs had left when pruned (the check of pruned candidates then runs some of
    # them anyway: that is the measurement's cost, not the search's, and is in online_steps).
    pruned = reached.steps_at_prune
    return {"replay_cells": len(finished), "replay_core_seconds": float(sum(r["wall_time"] for r in finished)),
            "online_runs": n_runs, "online_steps": int(sum(r["online_steps"] for r in online)),
            "online_core_seconds": float(sum(r["online_seconds"] for r in online)),
            "online_steps_unpruned": n_runs * log.steps,
            "pruner_saved_steps": int(sum(plan.online_seeds * log.steps - s for s in pruned.values()))}


def screen_ranks(low: float, high: float) -> str:
    """Whether the replay ranked the candidates as online runs did: 'yes' when rho's interval lies above 0, 'no'
    when it holds 0 (then the screen is not worth its cost on such a log: ``--screen none``), 'inverted' below 0,
    'unmeasured' without an interval (fewer than ``stats.correlation.MIN_INTERVAL_POINTS`` candidates with both
    scores)."""
    if math.isnan(low) or math.isnan(high):
        return "unmeasured"
    return "yes" if low > 0 else ("inverted" if high < 0 else "no")


def screened_halving(cands: list[dict[str, Any]], curves: dict[int, list[float]], plan: TunePlan,
                     stops: list[int], found: dict[str, Any]) -> JsonObject:
    """The default pipeline replayed on complete curves: the replay's top ``REGRET_K`` go online and successive
    halving picks among them. Its online steps against the online-only halving's over every candidate (the runs
    the screen saves, or loses when negative), and both in core-hours at this study's measured online pace, the
    screen's own replay cells added to its side."""
    k = min(REGRET_K, len(cands))
    top = [r["candidate"] for r in sorted(cands, key=lambda r: (-r["replay"], r["candidate"]))[:k]]
    pick, spent = simulate_halving({c: curves[c] for c in top}, plan.reduction, stops, plan.online_seeds)
    best = max(curves[c][-1] for c in curves)
    only = found["online_only_halving"]
    cost = found["cost"]
    pace = cost["online_core_seconds"] / cost["online_steps"] if cost["online_steps"] else math.nan
    steps_per_run = stops[-1]
    return {"k": k, "top": top, "pick": pick, "pick_online": curves[pick][-1], "regret": best - curves[pick][-1],
            "online_only_regret": best - only["pick_online"], "steps": spent,
            "runs_saved": (only["steps"] - spent) / steps_per_run,
            "core_hours_saved": ((only["steps"] - spent) * pace - cost["replay_core_seconds"]) / 3600}


#: Priors of no information drawn to measure what a wrong prior costs (the replay's scores shuffled over the
#: candidates, a fixed seed).
SHUFFLED_PRIORS = 200


def prior_halving(cands: list[dict[str, Any]], curves: dict[int, list[float]], plan: TunePlan,
                  stops: list[int]) -> JsonObject:
    """The fallback replayed on complete curves (``tune.prior_halving``): the replay as the order of play, against
    the same schedule with no prior (the synchronous halving's steps, in its order) and with the replay's scores
    shuffled over the candidates (a prior of no information); each with the stand-ins ``--pruner prior`` uses (the
    upper end of the calibration's 95 % prediction interval) and with the line itself (``*_point``). Each: the pick,
    its regret, the online steps in all and the steps spent when the pick reached the end."""
    best = max(c[-1] for c in curves.values())
    replay = {r["candidate"]: float(r["replay"]) for r in cands}

    def run(prior: dict[int, float], level: float) -> JsonObject:
        got = simulate_prior_halving(curves, prior, plan.reduction, stops, plan.online_seeds, level)
        return {"pick": got.pick, "regret": best - curves[got.pick][-1], "steps": got.steps,
                "steps_to_pick": got.steps_to_pick, "finished": len(got.finished)}

    def shuffled(level: float) -> JsonObject:
        rng = np.random.default_rng(0)
        names, scores = list(replay), list(replay.values())
        got = [run(dict(zip(names, rng.permutation(scores), strict=True)), level) for _ in range(SHUFFLED_PRIORS)]
        return {"draws": SHUFFLED_PRIORS, "steps_mean": float(np.mean([g["steps"] for g in got])),
                "steps_max": int(max(g["steps"] for g in got)),
                "steps_to_pick_mean": float(np.mean([g["steps_to_pick"] for g in got])),
                "steps_to_pick_p95": float(np.percentile([g["steps_to_pick"] for g in got], 95)),
                "regret_zero_share": float(np.mean([g["regret"] == 0 for g in got])),
                "regret_max": float(max(g["regret"] for g in got))}

    return {"level": STAND_IN_LEVEL, "replay": run(replay, STAND_IN_LEVEL), "replay_point": run(replay, 0.0),
            "no_prior": run(dict.fromkeys(replay, 0.0), STAND_IN_LEVEL),
            "shuffled": shuffled(STAND_IN_LEVEL), "shuffled_point": shuffled(0.0)}


def _settings(row: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted(json.loads(row["settings"]).items()))


def run_rows(plan: TunePlan, log: ReplayLog, folder: Path, reached: Reached) -> list[Row]:
    """One row per online run: arm, seed, steps done, status and the outcome so far."""
    arms = {**reached.arms, **{a.candidate: a for a in references(plan)}}
    out = []
    for n, arm in sorted(arms.items()):
        for r in runs_of(plan, log, folder, arm):
            st = run_state(r)
            out.append({"candidate": n, "arm": arm.folder_name, "policy": arm.policy, "seed": r.seed,
                        "steps_done": st["steps_done"], "status": st["status"],
                        "outcome_so_far": outcome_of(st["evals"], plan.outcome),
                        "pruned_at": reached.pruned_at.get(n, 0)})
    return out


@dataclass(frozen=True)
class StudyOutcome:
    """What a study measured: ``summary`` as ``tune-summary.json`` holds it (the JSON boundary: the plan, rho,
    regret, cost, the best candidate, the halving simulations) and ``rows``, one per candidate and reference as
    ``candidates.parquet`` holds them (the Arrow boundary)."""

    summary: Mapping[str, Any]
    rows: tuple[Mapping[str, Any], ...]

    @property
    def rho(self) -> Interval:
        """Spearman's rho between the replay's and the online scores, with its bootstrap interval over the
        candidates both scored (NaN with too few)."""
        s = self.summary
        return Interval(s["rho"], s["rho_low"], s["rho_high"], s["rho_points"], "percentile bootstrap")

    @property
    def best(self) -> Mapping[str, Any] | None:
        """The online best candidate (chosen after looking: exploratory), or None before any finished."""
        return self.summary.get("best")

    @property
    def cost(self) -> Mapping[str, Any]:
        return self.summary["cost"]

    def to_dict(self) -> JsonObject:
        """The summary, as written to ``tune-summary.json``."""
        return dict(self.summary)


def write_tables(plan: TunePlan, log: ReplayLog, folder: Path, reached: Reached) -> StudyOutcome:
    """candidates.parquet, online-runs.parquet and tune-summary.json; returns the summary with the rows."""
    rows = arm_rows(plan, log, folder, reached, list(reached.candidates))
    records = FolderRecords(folder)
    records.write(folder / "candidates.parquet", pa.Table.from_pylist(rows))
    records.write(folder / "online-runs.parquet", pa.Table.from_pylist(run_rows(plan, log, folder, reached)))
    summary = summarise_study(plan, log, folder, reached, rows)
    write_text(folder / SUMMARY, json.dumps(summary, indent=1, default=str))
    return StudyOutcome(summary, tuple(rows))


def tune_study(plan: TunePlan, log: ReplayLog, space: tuple[Param, ...], folder: Path, pool: TaskPool,
               force: bool = False, reuse: tuple[Path, ...] = (),
               on_progress: Callable[[str, int, int], None] | None = None) -> StudyOutcome:
    """``sparq-replay tune``'s library entry: run (or continue) the study, write its tables and summary."""
    reached = run_tune(plan, log, space, Path(folder), pool, force, reuse, on_progress)
    return write_tables(plan, log, Path(folder), reached)
