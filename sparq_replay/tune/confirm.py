"""Online confirmation: the chosen candidates as online runs, beside random and the paper's settings, with the
hopeless ones stopped early by successive halving.

Every confirmed candidate runs ``online_seeds`` online runs (the online frontier's seeds, from the log's seed + 1
on). The runs pause at each rung (a fraction of the run: ``collect_run``'s ``stop_at``, at a checkpoint) and a
candidate's **intermediate value** is the mean over its seeds of the outcome so far; at each rung the best
1/``reduction`` of the candidates still running go on (at least one), the rest are pruned and their runs stay
paused (resumable: ``check_pruned`` of them, the best first, are run to the end anyway to see whether the pruner
dropped a winner). Random and the paper's settings are references, never pruned.

The halving is synchronous: every candidate reports at a rung before any is judged (Jamieson & Talwalkar 2016).
Optuna's ``SuccessiveHalvingPruner`` is the asynchronous form: it judges each trial against those that reached
the rung before it, so with a handful of candidates run side by side the first one judged always goes on, and
which one that is would be the order of the loop. The study still records every intermediate value, and each
pruned trial as pruned, in Optuna's storage.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from sparq_replay.config import cube_seed_of, safe_name
from sparq_replay.log.reader import open_run
from sparq_replay.online.runs import OnlineRun, online_config
from sparq_replay.querying.tuning import query_digest
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.rows import Row
from sparq_replay.stats.intervals import BASELINE
from sparq_replay.stats.outcomes import Outcome
from sparq_replay.tune.plan import TunePlan


@dataclass(frozen=True)
class Arm:
    """One confirmed candidate or reference: its id in the study, policy and settings."""

    candidate: int
    """The candidate's number; -1 random, -2 the paper's settings."""
    policy: str
    settings: tuple[tuple[str, Any], ...]

    @property
    def folder_name(self) -> str:
        """Where its runs go under ``online/``: 'log' for the references (the online frontier's layout, so its
        random and policy runs are reused by linking), else a digest of the candidate's settings (a candidate of
        the same settings in another study is the same run)."""
        return "log" if not self.settings else f"q{query_digest(self.settings)}"

    @property
    def reference(self) -> bool:
        return self.candidate < 0


def references(plan: TunePlan) -> list[Arm]:
    return [Arm(-1, BASELINE, ()), Arm(-2, plan.policy, ())]


def runs_of(plan: TunePlan, log: ReplayLog, folder: Path, arm: Arm) -> list[OnlineRun]:
    """An arm's online runs, one per online seed, on the log's cubes."""
    cube_seed = cube_seed_of(log.config, plan.log_seed)
    where = Path(folder).resolve() / "online" / arm.folder_name / safe_name(f"b{plan.budget_pct:g}")
    return [OnlineRun(arm.folder_name, arm.policy, plan.budget_pct, s, where,
                      online_config(log.config, log.steps, cube_seed, plan.budget_pct, arm.policy, s,
                                    plan.sparq_tuning, arm.settings))
            for s in plan.online_seed_list()]


def rung_steps(plan: TunePlan, steps: int) -> list[int | None]:
    """The pause points of the online runs (the last, None, is the end)."""
    if not plan.pruner.prunes:
        return [None]
    return [*sorted({max(1, round(steps * r)) for r in plan.rungs}), None]


def outcome_of(evals: Sequence[dict[str, Any]], outcome: Outcome) -> float:
    """The outcome of a run's evaluations so far: the last held-out success, or the mean of the last k."""
    ordered = sorted(evals, key=lambda e: e["step"])
    return Outcome(outcome).of([e["success_rate"] for e in ordered])


class RunState(TypedDict):
    """What an online run has done so far (:func:`run_state`)."""

    steps_done: int
    status: str
    evals: list[Row]
    """Its ``evals`` rows so far."""


def run_state(run: OnlineRun) -> RunState:
    """What a run has done so far: its steps, status and evaluations."""
    handle = open_run(run.run_dir)
    return RunState(steps_done=handle.manifest.steps_done, status=handle.manifest.status,
                    evals=handle.read("evals").to_pylist())


def arm_value(runs: Sequence[OnlineRun], outcome: str, until: int | None = None) -> tuple[float, dict[int, float]]:
    """An arm's mean outcome over its runs' evaluations (up to step ``until``), and each seed's."""
    per_seed = {r.seed: outcome_of([e for e in run_state(r)["evals"] if until is None or e["step"] <= until],
                                   outcome) for r in runs}
    return float(np.mean(list(per_seed.values()))), per_seed


def halve(values: dict[int, float], reduction: int) -> set[int]:
    """Successive halving at one rung: the candidates that go on, the best ceil(n / reduction) by value (ties by
    the smaller candidate number); NaN values never go on unless nothing else does."""
    keep = max(1, math.ceil(len(values) / reduction))
    order = sorted(values, key=lambda c: (math.isnan(values[c]), -values[c] if not math.isnan(values[c]) else 0, c))
    return set(order[:keep])


def simulate_halving(curves: dict[int, list[float]], reduction: int, steps_per_rung: Sequence[int],
                     runs_per_candidate: int) -> tuple[int, int]:
    """Successive halving replayed on complete curves (``curves[c][j]``: candidate c's value at rung j, the last
    the final): the pick, and the online steps it spends (each candidate's runs to the rung where it stops)."""
    alive = set(curves)
    spent = 0
    for j, until in enumerate(steps_per_rung):
        last = j == len(steps_per_rung) - 1
        if last:
            spent += len(alive) * runs_per_candidate * until
            break
        kept = halve({c: curves[c][j] for c in alive}, reduction)
        spent += (len(alive) - len(kept)) * runs_per_candidate * until
        alive = kept
    final = len(steps_per_rung) - 1
    pick = max(sorted(alive), key=lambda c: curves[c][final])
    return pick, spent
