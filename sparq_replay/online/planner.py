"""The online frontier's planner: what a design will cost before its first run, and what an undecided pair would
need after its last look.

Forecasts are simulations of the design itself (``stats.group_sequential.simulate`` draws, the same rule that
stops a pair): each pair's paired differences are drawn normal with an assumed mean and sd (a pilot's, after the
first look; before any run, ``--expect-sd`` and a few assumed differences), the pairs of one budget together, so
that random's cell, which every pair of its budget shares, grows to the furthest of them. Runs are online runs of
the log's config; core-hours are runs times the measured seconds of one run (the log's own, or the folder's
finished online runs').
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import t as student_t

from sparq_replay.online.frontier import OnlinePlan
from sparq_replay.online.verdicts import PairVerdict
from sparq_replay.replay.frontier import BUDGET_FREE
from sparq_replay.stats.group_sequential import decided, running_mean_sd
from sparq_replay.stats.intervals import BASELINE, MARGIN

#: Simulated studies per forecast (the expected runs' Monte Carlo error is well under 1 %).
STUDIES = 4000
#: The most seeds a follow-up study is searched up to.
MOST_SEEDS = 400


@dataclass(frozen=True)
class Forecast:
    """A design's cost under assumed differences: per pair the chance it is decided by the last look and its
    expected seeds; in all, the expected and the maximum runs and core-hours."""

    pairs: list[dict[str, Any]]
    expected_runs: float
    max_runs: int
    seconds_per_run: float

    @property
    def expected_core_hours(self) -> float:
        return self.expected_runs * self.seconds_per_run / 3600

    @property
    def max_core_hours(self) -> float:
        return self.max_runs * self.seconds_per_run / 3600


def _stops(plan: OnlinePlan, draw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per simulated study: the seeds at which the design stops and whether it decided."""
    looks = np.asarray(plan.planned_looks())
    mean, sd = running_mean_sd(draw[:, : looks[-1]])
    mean, sd = mean[:, looks - 1], sd[:, looks - 1]
    if plan.design.has_planned_looks:
        crit = plan.group_design().critical
    elif plan.design.forecastable:  # the fixed design: one look, the t interval
        crit = student_t.isf(0.025, looks - 1)
    else:
        raise ValueError("the planner forecasts the group and fixed designs (the anytime one: docs/statistics.md)")
    half = crit * sd / np.sqrt(looks)
    dec = decided(mean - half, mean + half, MARGIN)
    first = np.where(dec.any(axis=1), dec.argmax(axis=1), len(looks) - 1)
    return looks[first], dec.any(axis=1)


def forecast(plan: OnlinePlan, means: Mapping[tuple[str, float], float], sds: Mapping[tuple[str, float], float],
             seconds_per_run: float, seed: int = 0) -> Forecast:
    """The design's runs under normal differences with ``means`` and ``sds`` per (policy, budget) pair."""
    rng = np.random.default_rng(seed)
    looks = plan.planned_looks()
    stops: dict[tuple[str, float], np.ndarray] = {}
    pairs = []
    for policy, _, budget in plan.pairs():
        key = (policy, budget)
        draw = rng.normal(means[key], sds[key], (STUDIES, looks[-1]))
        stop, dec = _stops(plan, draw)
        stops[key] = stop
        pairs.append({"policy": policy, "budget_pct": budget, "assumed_diff": means[key], "assumed_sd": sds[key],
                      "decided_share": float(dec.mean()), "expected_seeds": float(stop.mean()),
                      "max_seeds": looks[-1]})
    runs = np.zeros(STUDIES)
    for policy, budget in plan.cells():
        if policy == BASELINE:
            mine = [stops[(p, b)] for p, _, b in plan.pairs() if b == budget]
        elif policy in BUDGET_FREE:
            mine = [stops[(policy, b)] for b in plan.budgets]
        else:
            mine = [stops[(policy, budget)]]
        runs += np.max(mine, axis=0) if mine else looks[0]
    return Forecast(pairs, float(runs.mean()), len(plan.cells()) * looks[-1], seconds_per_run)


def seeds_to_decide(mean: float, sd: float, probabilities: Sequence[float] = (0.8, 0.9), seed: int = 0) -> list[int]:
    """For a pair left undecided: the seeds a new fixed-n study (t interval) needs to decide its verdict with each
    probability, if the difference is ``mean`` with spread ``sd``; ``MOST_SEEDS + 1`` if more than that."""
    rng = np.random.default_rng(seed)
    draw = rng.normal(mean, max(sd, 1e-9), (STUDIES, MOST_SEEDS))
    n = np.arange(1, MOST_SEEDS + 1)
    m, s = running_mean_sd(draw)
    half = np.full_like(m, np.inf)  # one seed: no interval
    half[:, 1:] = student_t.isf(0.025, n[1:] - 1) * s[:, 1:] / np.sqrt(n[1:])
    share = decided(m - half, m + half, MARGIN).mean(axis=0)
    return [int(np.argmax(share >= p) + 1) if (share >= p).any() else MOST_SEEDS + 1 for p in probabilities]


def assumed(plan: OnlinePlan, diff: float, sd: float) -> tuple[dict[tuple[str, float], float], dict[tuple[str, float], float]]:
    """Every pair with the same assumed difference and spread (before any run)."""
    keys = [(p, b) for p, _, b in plan.pairs()]
    return {k: diff for k in keys}, {k: sd for k in keys}


def from_verdicts(verdicts: Sequence[Mapping[str, Any]], sd: float) -> tuple[dict[tuple[str, float], float],
                                                                            dict[tuple[str, float], float]]:
    """A pilot's differences and spreads, from verdict rows (``sd`` where a row has none)."""
    means = {(v["policy"], v["budget_pct"]): float(v["diff"]) for v in verdicts}
    sds = {(v["policy"], v["budget_pct"]): float(v["diff_sd"]) if v.get("diff_sd") == v.get("diff_sd")
           and v.get("diff_sd") is not None else sd for v in verdicts}
    return means, sds


def seconds_per_run(folder: Any, log_steps_wall: float) -> float:
    """The measured seconds of one online run: the median of the folder's finished runs (their last step's wall
    time), else the log's own run (it took the same steps on this machine)."""
    from pathlib import Path

    import pyarrow.parquet as pq

    walls = []
    for steps in sorted(Path(folder).glob("online/*/*/*/steps")):
        parts = sorted(steps.glob("*.parquet"))
        if parts:
            walls.append(float(pq.read_table(parts[-1], columns=["wall_time"]).column("wall_time").to_pylist()[-1]))
    return float(np.median(walls)) if walls else float(log_steps_wall)


def plan_forecasts(plan: OnlinePlan, folder: Any, log_steps_wall: float, expect_sd: float) -> list[tuple[str, Forecast]]:
    """The forecasts ``frontier --online`` prints before it runs: from the folder's pilot (its last verdicts) if it
    has one, else under every pair at 0, the margin's half, the margin and twice it, with spread ``expect_sd``."""
    from pathlib import Path

    import pyarrow.parquet as pq

    seconds = seconds_per_run(folder, log_steps_wall)
    pilot = Path(folder) / "verdicts.parquet"
    if pilot.exists():
        rows = pq.read_table(pilot).to_pylist()
        if {(v["policy"], v["budget_pct"]) for v in rows} == {(p, b) for p, _, b in plan.pairs()}:
            return [("the pilot's differences and spreads", forecast(plan, *from_verdicts(rows, expect_sd), seconds))]
    return [(f"every difference {d:+.2f}, sd {expect_sd:.2f}", forecast(plan, *assumed(plan, d, expect_sd), seconds))
            for d in (0.0, MARGIN / 2, MARGIN, 2 * MARGIN)]


def follow_ups(verdicts: Sequence[PairVerdict]) -> dict[tuple[str, float], list[int]]:
    """For each undecided pair (not screened): :func:`seeds_to_decide` at 80 and 90 % from its own seeds."""
    return {v.pair: seeds_to_decide(float(v.diff), float(v.diff_sd)) for v in verdicts if v.open and v.has_spread}
