"""The explainer's pipeline: plan the cells each finding needs, reuse every finished one, compute, report.

Cells live in a frontier results folder: the one given with ``--frontier`` (its finished cells are reused,
new ones are added beside them) or ``<out>/cells``. Nothing a results folder already holds is recomputed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sparq_replay.cluster.pool import LocalPool, TaskPool
from sparq_replay.config import DEFAULT_EVAL_EPISODES
from sparq_replay.errors import InputError
from sparq_replay.explain.findings import (
    forgetting,
    label_efficiency,
    placement_headroom,
    query_value,
    sparq_anatomy,
    temporal_allocation,
)
from sparq_replay.explain.headline import headline
from sparq_replay.explain.interventions import ARMS as INTERVENTION_ARMS
from sparq_replay.explain.interventions import interventions_finding
from sparq_replay.explain.interventions import plan_runs as plan_intervention_runs
from sparq_replay.explain.online_counterparts import counterparts_finding, replay_groups, replay_side
from sparq_replay.explain.online_counterparts import plan_runs as plan_counterpart_runs
from sparq_replay.explain.scenarios import SCENARIOS, campaigns_dir, scenario_finding
from sparq_replay.explain.stability import load_base, stability_finding
from sparq_replay.explain.sweep import AXES, sweep_finding
from sparq_replay.online.runs import finished, link_complete_runs
from sparq_replay.replay.frontier import (
    RECORD,
    RESULTS_ROOT,
    FrontierPlan,
    FrontierStore,
    default_folder,
    read_record,
    resolve_seeds,
    run_unfinished,
    validate_budgets,
)
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.report.writer import Finding, write_report
from sparq_replay.stats.intervals import MIN_SEEDS_FOR_CI

ProgressCallback = Callable[[str, int, int], None]
"""(label, done, total) for each group of cells."""


@dataclass(frozen=True)
class ExplainOptions:
    """What the explainer measures and where."""

    log: Path
    out: Path
    frontier: Path | None = None
    seeds: tuple[int, ...] = (0, 1, 2)
    requested: tuple[float, ...] = (5.0, 10.0, 20.0)
    grid_points: int = 7
    headroom_points: int = 2
    window: int = 100
    curve_points: int = 1
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    scenarios: tuple[str, ...] = ()
    scenario_budget: float = 2.0
    sweep: tuple[str, ...] = ()
    """Axes of the boundary sweep (``sweep.AXES``)."""
    sweep_ceiling: tuple[int, int, int] = (8, 2, 2)
    """The sweep's ceiling search at each point: population, elite, generations."""
    intervention_seeds: tuple[int, ...] = ()
    """Learner seeds of the online interventions (``explain/interventions.py``); none: not run."""
    intervention_budget: float = 10.0
    counterpart_seeds: tuple[int, ...] = ()
    """Learner seeds of the replay findings' online counterparts (``explain/online_counterparts.py``); none: not
    run."""


def default_out(run_id: str, root: Path = RESULTS_ROOT) -> Path:
    """Where the report over run ``run_id`` goes unless told otherwise."""
    return Path(root) / f"explain-{run_id}"


def resolve_options(log_dir: Path, log: ReplayLog, frontier: Path | None, out: Path | None,
                    budgets: tuple[float, ...] | None, seeds: int | tuple[int, ...], results: Path = RESULTS_ROOT,
                    **settings: Any) -> ExplainOptions:
    """The explainer's options with every default resolved: the frontier folder (the log's default one under
    ``results`` if it exists), the report folder, the budgets (the frontier's, else 5, 10, 20) and the seeds (the
    ones given, or that many from the log's)."""
    run_id = log.run.manifest.run_id
    logged = default_folder(run_id, results, ReplayMode.LOGGED)  # the explainer's cells are logged replays
    if frontier is None and (logged / RECORD).exists():
        frontier = logged
    record = read_record(frontier) if frontier is not None else None
    if record is not None and record.get("replay", "logged") != ReplayMode.LOGGED:
        raise InputError(f"{frontier} holds a {record['replay']!r} replay; the explainer adds 'logged' cells: give "
                         f"it a logged frontier folder (`sparq-replay frontier --replay logged` makes {logged})")
    if budgets is None:
        budgets = tuple(float(b) for b in record["budgets"]) if record else (5.0, 10.0, 20.0)
    return ExplainOptions(log=Path(log_dir), out=out or default_out(run_id, results), frontier=frontier,
                          seeds=resolve_seeds(log.run.manifest.seed, seeds), requested=budgets, **settings)


@dataclass(frozen=True)
class ExplainRequest:
    """What ``sparq-replay explain`` asks, as given: the log (or the runs folder's one), the folders, and the
    settings (``scenarios`` comma-separated keys, ``sweep`` comma-separated axes or 'all')."""

    log: Path | None
    runs_root: Path
    results: Path
    frontier: Path | None = None
    out: Path | None = None
    budgets: tuple[float, ...] | None = None
    seeds: int | tuple[int, ...] = 3
    scenarios: str = ""
    sweep: str = ""
    interventions: int = 0
    """Online interventions, this many seeds a cell (0: none)."""
    intervention_budget: float = 10.0
    online_counterparts: int = 0
    """The replay findings' online counterparts, this many seeds a cell (0: none)."""
    window: int = 100
    grid_points: int = 7
    headroom_points: int = 2
    eval_episodes: int = DEFAULT_EVAL_EPISODES


def plan_explain(request: ExplainRequest) -> tuple[ExplainOptions, ReplayLog]:
    """An explain request checked: the log, the scenarios and sweep axes, and the options with their defaults
    resolved. Everything the explainer would refuse is refused here, in one line."""
    r = request
    if r.window < 1 or r.grid_points < 2 or r.headroom_points < 1 or r.eval_episodes < 1 or min(
            r.interventions, r.online_counterparts) < 0:
        raise InputError("`window`, `headroom_points` and `eval_episodes` must be >= 1, `grid_points` >= 2, "
                         "`interventions` and `online_counterparts` >= 0")
    keys = tuple(k for k in r.scenarios.split(",") if k)
    unknown = [k for k in keys if k not in SCENARIOS and k not in ONLINE_SCENARIOS]
    if unknown:
        raise InputError(f"unknown scenario {unknown[0]!r} (known: {', '.join([*SCENARIOS, *ONLINE_SCENARIOS])})")
    axes = tuple(AXES) if r.sweep == "all" else tuple(a for a in r.sweep.split(",") if a)
    unknown = [a for a in axes if a not in AXES]
    if unknown:
        raise InputError(f"unknown sweep axis {unknown[0]!r} (known: {', '.join(AXES)}, or all)")
    if r.budgets is not None:
        validate_budgets(r.budgets)
    validate_budgets((r.intervention_budget,))
    log_dir, replay_log = resolve_log(r.log, r.runs_root)
    first = replay_log.run.manifest.seed + 1  # as validate's and the online frontier's runs, so they are shared
    opts = resolve_options(log_dir, replay_log, r.frontier, r.out, r.budgets, r.seeds, r.results, scenarios=keys,
                           sweep=axes, intervention_seeds=tuple(range(first, first + r.interventions)),
                           intervention_budget=r.intervention_budget,
                           counterpart_seeds=tuple(range(first, first + r.online_counterparts)),
                           grid_points=r.grid_points, headroom_points=r.headroom_points, window=r.window,
                           eval_episodes=r.eval_episodes)
    return opts, replay_log


SECONDS_PER_ONLINE_STEP = 0.017
"""Measured here: 82 online runs of the quick log's config (3,000 steps) took 48 s of training each on average
(38 to 78 s, the other core busy), so about 17 ms a step."""


def _online_plans(opts: ExplainOptions, log: ReplayLog) -> dict[str, list]:
    plans = {}
    if opts.intervention_seeds:
        plans["interventions"] = plan_intervention_runs(log, opts.out / "interventions", opts.intervention_budget,
                                                        opts.intervention_seeds)
    if opts.counterpart_seeds:
        plans["online counterparts"] = plan_counterpart_runs(log, opts.out / "online", opts.requested,
                                                             opts.counterpart_seeds)
    return plans


def online_cost(opts: ExplainOptions, log: ReplayLog) -> str:
    """What the online parts (interventions, online counterparts) will cost, said before they start: the runs
    not yet made and the time they take. A run both parts share (same policy, budget and seed) is counted once."""
    parts, todo = [], set()
    for name, runs in _online_plans(opts, log).items():
        mine = {(r.policy, r.budget_pct, r.seed) for r in runs if not finished(r)}
        parts.append(f"{name} {len(mine)} of {len(runs)}")
        todo |= mine
    hours = len(todo) * log.steps * SECONDS_PER_ONLINE_STEP / 3600
    return (f"online runs of {log.steps} steps to make: {'; '.join(parts)} ({len(todo)} in all), about "
            f"{hours:.1f} hours on one core (measured here: about {1000 * SECONDS_PER_ONLINE_STEP:.0f} ms a step); "
            "they resume if interrupted")


def _store(opts: ExplainOptions, log: ReplayLog, policies: tuple[str, ...], budgets: tuple[float, ...]) -> FrontierStore:
    if opts.frontier is not None:
        meta = read_record(opts.frontier)
        plan = FrontierPlan(meta["log"], budgets, policies, opts.seeds, meta["curve_points"], meta["eval_episodes"],
                            meta["sparq_tuning"])
        return FrontierStore(opts.frontier, plan, log, record=False)
    plan = FrontierPlan(str(Path(opts.log).resolve()), budgets, policies, opts.seeds, opts.curve_points,
                        opts.eval_episodes)
    return FrontierStore(opts.out / "cells", plan, log, record=False)


def _cells(store: FrontierStore, runner: CellRunner, label: str, progress: ProgressCallback | None) -> tuple[list, list]:
    """Run what the store lacks of its plan; return the plan's frontier rows and queries."""
    run_unfinished(store, runner, lambda done, total, spec: progress(label, done, total) if progress else None)
    return store.load("frontier").to_pylist(), store.load("queries").to_pylist()


def label_grid(steps: int, max_pct: float, points: int) -> list[float]:
    """Budgets (% of steps) for label counts on a log scale from 4 up to the largest requested budget."""
    top = max(4, int(max_pct / 100 * steps))
    labels = sorted({round(v) for v in np.geomspace(4, top, points)})
    return [100.0 * n / steps for n in labels]


@dataclass(frozen=True)
class ExplainReport:
    """What :func:`explain` wrote and found."""

    paths: dict[str, Path]
    """The report's files by kind (html, md, json)."""
    findings: list[Finding]
    """The findings, in report order."""


ONLINE_SCENARIOS = {"e": "aim observed (online)"}
"""Scenarios measured by online runs rather than replay cells (``explain/stability.py``)."""


def _online_counterparts(opts: ExplainOptions, log: ReplayLog, runner: CellRunner, pool: TaskPool,
                         progress: ProgressCallback | None) -> Finding:
    """The counterparts' replay cells (the explainer's seeds), then their online runs, which first take the
    interventions' finished runs of the same policy, budget and seed (hard links)."""
    replay = replay_side((_store(opts, log, policies, budgets) for policies, budgets in replay_groups(opts.requested)),
                         runner, lambda d, t: progress("online counterparts (replay)", d, t) if progress else None)
    folder = opts.out / "online"
    if (opts.out / "interventions").exists():
        link_complete_runs(opts.out / "interventions", folder)
    return counterparts_finding(log, folder, opts.requested, opts.counterpart_seeds, replay, pool, progress)


def explain(opts: ExplainOptions, log: ReplayLog, runner: CellRunner,
            progress: ProgressCallback | None = None, pool: TaskPool | None = None) -> ExplainReport:
    """Compute every finding and write the report under ``opts.out``; online scenarios run on ``pool`` (default:
    one local process)."""
    pool = pool or LocalPool(1)
    findings = _log_findings(opts, log, runner, progress) + _chosen_findings(opts, log, runner, pool, progress)
    if opts.counterpart_seeds:
        findings.insert(0, _online_counterparts(opts, log, runner, pool, progress))
    head = headline(findings)
    if head is not None:
        findings.insert(0, head)
    preamble = (f"Log {log.run.manifest.run_id}: {log.steps} steps, {log.episodes} episodes. Seeds per cell: "
                f"{len(opts.seeds)} (bootstrap intervals over fewer than {MIN_SEEDS_FOR_CI} seeds are rough). Each "
                "sentence is measured from replay cells (SAC retrained per cell, evaluated in PyBullet on the "
                "held-out cubes), from the log itself, or, for scenario (e), the interventions and the online "
                "counterparts, from online runs (their sentences give the seeds). Replay numbers are estimates of "
                "online runs, not online runs: sparq-replay validate measures their error for this log "
                "(docs/fidelity.md). 'hindsight' knows the whole log: not achievable online.")
    opts.out.mkdir(parents=True, exist_ok=True)
    return ExplainReport(write_report(findings, opts.out, "Why does Random do so well here?", preamble), findings)


def _log_findings(opts: ExplainOptions, log: ReplayLog, runner: CellRunner,
                  progress: ProgressCallback | None) -> list[Finding]:
    """The findings every report has, from the log and its replay cells: label efficiency, placement headroom,
    query value, SPARQ's anatomy, temporal allocation, forgetting."""
    n = log.steps
    grid = label_grid(n, max(opts.requested), opts.grid_points)
    rows, _ = _cells(_store(opts, log, ("no_oracle", "random"), tuple(grid)), runner, "label efficiency", progress)
    eff, n95_labels = label_efficiency(rows, n, grid, opts.requested)
    anchor = 8.0 if math.isnan(n95_labels) or n95_labels < 2 else n95_labels
    heads = sorted({max(2, round(anchor / 2 ** k)) for k in range(opts.headroom_points)})
    head_pcts = tuple(100.0 * h / n for h in heads)
    rows_h, _ = _cells(_store(opts, log, ("random", "hindsight", "sparq", "uncertainty"), head_pcts), runner,
                       "placement headroom", progress)
    low = min(opts.requested)
    store_a = _store(opts, log, ("random", "sparq", "uncertainty", "always"), (low,))
    _rows_a, queries_a = _cells(store_a, runner, "allocation", progress)
    return [eff, placement_headroom(rows_h, list(head_pcts), n), query_value(log),
            sparq_anatomy(queries_a, log, low), temporal_allocation(queries_a, n, low, opts.window),
            forgetting(store_a.load("curves").to_pylist(), queries_a, n, low)]


def _chosen_findings(opts: ExplainOptions, log: ReplayLog, runner: CellRunner, pool: TaskPool,
                     progress: ProgressCallback | None) -> list[Finding]:
    """The findings the options ask for: the scenarios, the interventions, the sweep."""
    low = min(opts.requested)
    findings = []
    replayed = tuple(k for k in opts.scenarios if k in SCENARIOS)
    if replayed:
        findings.append(scenario_finding(dataclasses.replace(opts, scenarios=replayed), runner, progress))
    if "e" in opts.scenarios:
        findings.append(stability_finding(load_base(campaigns_dir()), opts.out / "scenarios" / "e", low,
                                          tuple(opts.seeds), pool, progress))
    if opts.intervention_seeds:
        replayed_arms, _ = _cells(_store(opts, log, INTERVENTION_ARMS, (opts.intervention_budget,)), runner,
                                  "interventions (replay)", progress)
        findings.append(interventions_finding(log, opts.out / "interventions", opts.intervention_budget,
                                              opts.intervention_seeds, pool, progress, replayed_arms))
    if opts.sweep:
        population, elite, generations = opts.sweep_ceiling
        findings.append(sweep_finding(opts.sweep, opts.out / "sweep", tuple(opts.seeds), runner,
                                      opts.eval_episodes, {"population": population, "elite": elite,
                                                           "generations": generations}, progress))
    return findings


__all__ = [
    "AXES",
    "ONLINE_SCENARIOS",
    "SCENARIOS",
    "ExplainOptions",
    "ExplainReport",
    "default_out",
    "explain",
    "label_grid",
    "online_cost",
    "plan_explain",
    "resolve_options",
]
