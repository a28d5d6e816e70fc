"""A validation's numbers: each run's outcomes, the replay against the online runs per (policy, budget), the
policies' rank agreement, and the decomposition of the replay's error into its sources.

Two outcomes of one run or cell, both held-out success on the log's held-out cubes:

* ``final``: the last evaluation's (the paper's headline);
* ``steady``: the mean over the last k evaluations, less moved by the learner's swings between evaluations.

Every comparison pairs a replay cell and an online run by their learner seed; a difference's interval is a
95 % bootstrap interval of the mean paired difference over the seeds both sides have.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, TypedDict

import numpy as np
from scipy.stats import kendalltau

from sparq_replay.replay.terms import ReplayMode
from sparq_replay.stats.intervals import by_seed, grouped, mean_ci, replay_verdict
from sparq_replay.stats.intervals import paired as paired_by_seed

OUTCOMES = ("final", "steady")


class OutcomeRow(TypedDict):
    """One run's or cell's outcomes (:func:`outcomes`)."""

    source: str
    policy: str
    budget_pct: float
    seed: int
    final: float
    steady: float
    steady_evals: int
    final_step: int


class PairedColumns(TypedDict):
    """A paired difference as a table's columns (:func:`paired`)."""

    diff: float
    diff_ci_low: float
    diff_ci_high: float
    paired_seeds: int


class ComparisonRow(PairedColumns):
    """One (replay mode, cubes, policy, budget, outcome) of validate's summary (:func:`compare`)."""

    replay: str
    cubes: str
    policy: str
    budget_pct: float
    outcome: str
    online: float
    online_ci_low: float
    online_ci_high: float
    online_seeds: int
    online_sd: float
    replay_mean: float
    replay_ci_low: float
    replay_ci_high: float
    replay_seeds: int
    replay_sd: float
    verdict: str


class RankRow(TypedDict):
    """The policies' order in the replay and online at one (replay mode, cubes, budget, outcome) (:func:`ranks`)."""

    replay: str
    cubes: str
    budget_pct: float
    outcome: str
    policies: int
    kendall_tau: float
    best_online: str
    best_replay: str
    same_best: bool
    order_online: str
    order_replay: str


class PartRow(PairedColumns):
    """One source of the logged replay's error at one (policy, budget, outcome) (:func:`decompose`)."""

    policy: str
    budget_pct: float
    outcome: str
    part: str
    minuend: str
    subtrahend: str


def source_name(kind: str, variant: str) -> str:
    """'online:log', 'online:fresh', 'replay:logged', 'replay:own', ..."""
    return f"{kind}:{variant}"


def outcomes(curves: Sequence[Mapping[str, Any]], last_k: int) -> list[OutcomeRow]:
    """One row per (source, policy, budget, seed) from its evaluation rows (``source``, ``step``,
    ``success_rate``): the final and the steady outcome, and how many evaluations the steady one averages."""
    rows: list[OutcomeRow] = []
    for (source, policy, budget, seed), group in grouped(curves, ("source", "policy", "budget_pct", "seed")):
        evals = sorted((r["step"], r["success_rate"]) for r in group)
        tail = [v for _, v in evals[-last_k:]]
        rows.append(OutcomeRow(source=source, policy=policy, budget_pct=budget, seed=seed, final=evals[-1][1],
                               steady=float(np.mean(tail)), steady_evals=len(tail), final_step=evals[-1][0]))
    return rows


def _by_seed(rows: Sequence[Mapping[str, Any]], source: str, policy: str, budget_pct: float, outcome: str) -> dict[int, float]:
    return by_seed(rows, outcome, source=source, policy=policy, budget_pct=budget_pct)


def paired(a: dict[int, float], b: dict[int, float]) -> PairedColumns:
    """:func:`sparq_replay.stats.intervals.paired` as a table's columns: diff, its interval, the seeds it rests on."""
    d = paired_by_seed(a, b)
    return PairedColumns(diff=d.mean, diff_ci_low=d.low, diff_ci_high=d.high, paired_seeds=d.seeds)


def compare(rows: Sequence[OutcomeRow], replays: Sequence[ReplayMode], cubes: Sequence[str],
            policies: Sequence[str], budgets: Sequence[float]) -> list[ComparisonRow]:
    """Per (replay mode, cubes, policy, budget, outcome): online and replay means with intervals, the paired
    difference replay - online with its interval, the verdict, and each side's spread over seeds."""
    out: list[ComparisonRow] = []
    for replay in replays:
        for c in cubes:
            for b in budgets:
                for p in policies:
                    for o in OUTCOMES:
                        on = _by_seed(rows, source_name("online", c), p, b, o)
                        re = _by_seed(rows, source_name("replay", replay), p, b, o)
                        if not re or not on:  # a mode or online run not made (own-actions, fresh budgets)
                            continue
                        mo, lo_o, hi_o = mean_ci(list(on.values()))
                        mr, lo_r, hi_r = mean_ci(list(re.values()))
                        d = paired(re, on)
                        out.append(ComparisonRow(
                            replay=replay, cubes=c, policy=p, budget_pct=b, outcome=o,
                            online=mo, online_ci_low=lo_o, online_ci_high=hi_o, online_seeds=len(on),
                            online_sd=_sd(on.values()), replay_mean=mr, replay_ci_low=lo_r,
                            replay_ci_high=hi_r, replay_seeds=len(re), replay_sd=_sd(re.values()),
                            **d, verdict=replay_verdict(d["diff_ci_low"], d["diff_ci_high"]),
                        ))
    return out


def _sd(values: Any) -> float:
    x = list(values)
    return float(np.std(x, ddof=1)) if len(x) > 1 else math.nan


def ranks(comparison: Sequence[ComparisonRow]) -> list[RankRow]:
    """Per (replay mode, cubes, budget, outcome): Kendall's tau between the policies' replay and online means,
    and whether both name the same best policy."""
    out: list[RankRow] = []
    for (replay, c, b, o), rs in grouped(comparison, ("replay", "cubes", "budget_pct", "outcome")):
        on, re = [r["online"] for r in rs], [r["replay_mean"] for r in rs]
        tau = math.nan
        if len(rs) >= 2 and np.ptp(on) > 0 and np.ptp(re) > 0:
            tau = float(kendalltau(re, on).statistic)
        best_on, best_re = rs[int(np.argmax(on))]["policy"], rs[int(np.argmax(re))]["policy"]
        out.append(RankRow(
            replay=replay, cubes=c, budget_pct=b, outcome=o, policies=len(rs), kendall_tau=tau,
            best_online=best_on, best_replay=best_re, same_best=best_on == best_re,
            order_online=" > ".join(r["policy"] for r in sorted(rs, key=lambda r: -r["online"])),
            order_replay=" > ".join(r["policy"] for r in sorted(rs, key=lambda r: -r["replay_mean"]))))
    return out


def decompose(rows: Sequence[OutcomeRow], replays: Sequence[ReplayMode], cubes: Sequence[str],
              policies: Sequence[str], budgets: Sequence[float]) -> list[PartRow]:
    """The logged replay's error against online runs on the log's cubes, split by source, per (policy, budget,
    outcome); each part a paired mean difference with its interval:

    * ``actions``: the unqueried steps' actions and outcomes (the logged learner's, not the cell's own):
      logged - own-actions (logged - own if own-actions was not run, which then also holds ``progress``);
    * ``progress``: SPARQ's progress statistics (the logged learner's stream, not its own): own-actions - own
      (own-actions runs only for policies that read them; for the others ``actions`` is logged - own);
    * ``states``: what the own replay still takes from the log (its states, cubes in the log's order and episode
      boundaries; online, a learner that succeeds sooner sees more cubes): own - online on the log's cubes;
    * ``total``: logged - online on the log's cubes (the parts add up to it, seed by seed);
    * ``cube sequence``: online on the log's cubes - online on fresh cubes: not an error of the replay, the
      difference between this log's cubes and another sequence (what a user wants predicted).

    Long mostly by this definition of the parts, which the code below follows part by part.
    """
    src = lambda kind, v: source_name(kind, v)  # noqa: E731
    out: list[PartRow] = []
    for b in budgets:
        for p in policies:
            for o in OUTCOMES:
                get = lambda s: _by_seed(rows, s, p, b, o)  # noqa: E731, B023
                parts: list[tuple[str, str, str]] = []
                logged, own_actions, own = ReplayMode.LOGGED, ReplayMode.OWN_ACTIONS, ReplayMode.OWN
                if "log" in cubes and logged in replays:
                    parts.append(("total", src("replay", logged), src("online", "log")))
                if logged in replays and own_actions in replays and get(src("replay", own_actions)):
                    parts.append(("actions", src("replay", logged), src("replay", own_actions)))
                    if own in replays:
                        parts.append(("progress", src("replay", own_actions), src("replay", own)))
                elif logged in replays and own in replays:
                    parts.append(("actions", src("replay", logged), src("replay", own)))
                if "log" in cubes:
                    last = own if own in replays else own_actions if own_actions in replays else None
                    if last:
                        parts.append(("states", src("replay", last), src("online", "log")))
                if "log" in cubes and "fresh" in cubes:
                    parts.append(("cube sequence", src("online", "log"), src("online", "fresh")))
                for name, a, bb in parts:
                    d = paired(get(a), get(bb))
                    if d["paired_seeds"]:  # skipped where a side was not run (e.g. fresh cubes at one budget)
                        out.append(PartRow(policy=p, budget_pct=b, outcome=o, part=name, minuend=a, subtrahend=bb,
                                           **d))
    return out
