"""The explainer's pipeline: plan the cells each finding needs, reuse every finished one, compute, report.

The cells are replays in the explainer's mode (``--replay``, the chain by default: each cell lives its own episodes,
as an online run does), except where a finding needs the log's own steps: hindsight (it places its labels on them)
and SPARQ's anatomy (it reads the log's gain at the steps SPARQ queried) are logged replays, and each says so. The
scenarios and the sweep replay logs of their own, logged (their ceiling search is non-causal).

Cells live in a frontier results folder of their mode: the one given with ``--frontier`` (its finished cells are
reused, new ones are added beside them), else the log's default frontier folder of that mode if it exists, else
``<out>/cells`` (logged) or ``<out>/cells-<mode>``. Nothing a results folder already holds is recomputed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sparq_replay.cluster.pool import LocalPool, TaskPool
from sparq_replay.config import DEFAULT_EVAL_EPISODES
from sparq_replay.errors import InputError
from sparq_replay.explain.ceiling import CeilingSettings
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
    DEFAULT_REPLAY,
    MIN_ATTEMPT_DRAWS,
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
from sparq_replay.replay.terms import DEFAULT_ATTEMPT_DRAWS, ReplayMode
from sparq_replay.report.writer import Finding, write_report
from sparq_replay.sim.tasks import DEFAULT_TASK
from sparq_replay.stats.intervals import MIN_SEEDS_FOR_CI

ProgressCallback = Callable[[str, int, int], None]
"""(label, done, total) for each group of cells."""


SWEEP_CEILING = CeilingSettings(population=8, elite=2, generations=2)
"""The sweep's ceiling search at each point: a small one (16 cells and 3 a seed), as a sweep has many points."""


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
    sweep_ceiling: CeilingSettings = SWEEP_CEILING
    """The sweep's ceiling search at each point (its cells' evaluation episodes are the explainer's)."""
    intervention_seeds: tuple[int, ...] = ()
    """Learner seeds of the online interventions (``explain/interventions.py``); none: not run."""
    intervention_budget: float = 10.0
    counterpart_seeds: tuple[int, ...] = ()
    """Learner seeds of the replay findings' online counterparts (``explain/online_counterparts.py``); none: not
    run."""
    replay: ReplayMode = DEFAULT_REPLAY
    """The causal cells' replay; the non-causal ones and those a finding reads the log's steps for are logged."""
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS
    """The chain's attempt model: the physics draws it is fitted on."""
    frontiers: tuple[Path, ...] = ()
    """Frontier folders whose cells are reused, at most one a mode (``frontier``, and the log's default ones)."""

    @property
    def ceiling_mode(self) -> ReplayMode:
        """The mode of the cells that need the log's steps: the explainer's own if it replays them, else logged."""
        return ReplayMode.LOGGED if self.replay.walks_chain else self.replay


def default_out(run_id: str, root: Path = RESULTS_ROOT) -> Path:
    """Where the report over run ``run_id`` goes unless told otherwise."""
    return Path(root) / f"explain-{run_id}"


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
    replay: str = DEFAULT_REPLAY
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS


def resolve_options(r: ExplainRequest, log_dir: Path, log: ReplayLog, scenarios: tuple[str, ...],
                    sweep: tuple[str, ...]) -> ExplainOptions:
    """The explainer's options with every default resolved: the frontier folders (the one given, and the log's
    default ones under ``results`` of the modes the explainer replays in, where they exist), the report folder, the
    budgets (the given frontier's, else 5, 10, 20), the seeds (the ones given, or that many from the log's) and the
    online parts' seeds (from the log's seed + 1 on, as validate's and the online frontier's runs, so they are
    shared)."""
    run_id = log.run.manifest.run_id
    replay = ReplayMode(r.replay)
    replay.check(log)
    modes = tuple(dict.fromkeys((replay, ReplayMode.LOGGED if replay.walks_chain else replay)))
    record = read_record(r.frontier) if r.frontier is not None else None
    if record is not None and record.get("replay", "logged") not in modes:
        raise InputError(f"{r.frontier} holds a {record['replay']!r} replay; the explainer adds "
                         f"{' and '.join(repr(m.value) for m in modes)} cells: give it a frontier folder of one of "
                         f"them (`sparq-replay frontier --replay {replay.value}` makes "
                         f"{default_folder(run_id, r.results, replay)})")
    found = [r.frontier] if r.frontier is not None else []
    for mode in modes:
        folder = default_folder(run_id, r.results, mode)
        if r.frontier is None and (folder / RECORD).exists():
            found.append(folder)
    budgets = r.budgets or (tuple(float(b) for b in record["budgets"]) if record else (5.0, 10.0, 20.0))
    first = log.run.manifest.seed + 1
    return ExplainOptions(
        log=Path(log_dir), out=r.out or default_out(run_id, r.results), frontier=r.frontier,
        seeds=resolve_seeds(log.run.manifest.seed, r.seeds), requested=budgets, grid_points=r.grid_points,
        headroom_points=r.headroom_points, window=r.window, eval_episodes=r.eval_episodes, scenarios=scenarios,
        sweep=sweep, intervention_seeds=tuple(range(first, first + r.interventions)),
        intervention_budget=r.intervention_budget, counterpart_seeds=tuple(range(first, first + r.online_counterparts)),
        replay=replay, attempt_draws=r.attempt_draws, frontiers=tuple(found))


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
    if r.attempt_draws < MIN_ATTEMPT_DRAWS:
        raise InputError(f"`attempt_draws` must be at least {MIN_ATTEMPT_DRAWS}, got {r.attempt_draws}")
    if r.attempt_draws != DEFAULT_ATTEMPT_DRAWS and not ReplayMode(r.replay).walks_chain:
        raise InputError("`attempt_draws` is the chain's attempt model's: leave it out with `replay` "
                         f"{ReplayMode(r.replay).value}")
    if r.budgets is not None:
        validate_budgets(r.budgets)
    validate_budgets((r.intervention_budget,))
    log_dir, replay_log = resolve_log(r.log, r.runs_root)
    task = replay_log.config.env.task
    if (keys or axes) and task != DEFAULT_TASK:
        raise InputError(f"the counter-scenarios and the sweep are variants of the {DEFAULT_TASK} task, and this is "
                         f"a {task!r} log: leave out --scenarios and --sweep")
    opts = resolve_options(r, log_dir, replay_log, keys, axes)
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


def _store(opts: ExplainOptions, log: ReplayLog, policies: tuple[str, ...], budgets: tuple[float, ...],
           mode: ReplayMode | None = None) -> FrontierStore:
    """The cells of ``policies`` at ``budgets`` in ``mode`` (default: the explainer's), in the frontier folder of
    that mode if one is reused, else under ``opts.out``."""
    mode = opts.replay if mode is None else mode
    draws = opts.attempt_draws if mode.walks_chain else DEFAULT_ATTEMPT_DRAWS
    for folder in opts.frontiers:
        meta = read_record(folder)
        if ReplayMode(meta.get("replay", "logged")) is mode:
            plan = FrontierPlan(meta["log"], budgets, policies, opts.seeds, meta["curve_points"], meta["eval_episodes"],
                                meta["sparq_tuning"], mode, meta.get("attempt_draws", draws))
            return FrontierStore(folder, plan, log, record=False)
    plan = FrontierPlan(str(Path(opts.log).resolve()), budgets, policies, opts.seeds, opts.curve_points,
                        opts.eval_episodes, replay=mode, attempt_draws=draws)
    return FrontierStore(opts.out / ("cells" if mode is ReplayMode.LOGGED else f"cells-{mode.value}"), plan, log,
                         record=False)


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
    return made_by(counterparts_finding(log, folder, opts.requested, opts.counterpart_seeds, replay, pool, progress),
                   f"online runs beside the {opts.replay.value} replay")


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
    ceiling = "" if opts.ceiling_mode is opts.replay else (
        f" Hindsight's headroom and SPARQ's anatomy read the log's own steps, so their cells are "
        f"{opts.ceiling_mode.value} replays.")
    preamble = (f"Log {log.run.manifest.run_id}: {log.steps} steps, {log.episodes} episodes. Seeds per cell: "
                f"{len(opts.seeds)} (bootstrap intervals over fewer than {MIN_SEEDS_FOR_CI} seeds are rough). Each "
                "sentence is measured from replay cells (SAC retrained per cell, evaluated in PyBullet on the "
                "held-out cubes), from the log itself, or, for scenario (e), the interventions and the online "
                "counterparts, from online runs (their sentences give the seeds); the replay that made a sentence "
                f"is named at its end in brackets. The replay cells are {opts.replay.value} replays.{ceiling} "
                "Replay numbers are estimates of online runs, not online runs: their measured error is on "
                "docs/results/chain.md (chain) and docs/results/fidelity.md (logged), and sparq-replay validate "
                "measures it for this log. 'hindsight' knows the whole log: not achievable online.")
    opts.out.mkdir(parents=True, exist_ok=True)
    return ExplainReport(write_report(findings, opts.out, "Why does Random do so well here?", preamble), findings)


def made_by(finding: Finding, replay: str) -> Finding:
    """``finding`` with the replay that made its cells named at the end of its sentence and in its numbers."""
    return dataclasses.replace(finding, sentence=f"{finding.sentence} [{replay}]",
                               numbers={**finding.numbers, "made_by": replay})


def _log_findings(opts: ExplainOptions, log: ReplayLog, runner: CellRunner,
                  progress: ProgressCallback | None) -> list[Finding]:
    """The findings every report has, from the log and its replay cells: label efficiency, placement headroom,
    query value, SPARQ's anatomy, temporal allocation, forgetting. Hindsight's headroom and SPARQ's anatomy read
    the log's steps, so their cells are the ceiling mode's (logged, when the explainer walks a chain)."""
    n, mode, ceiling = log.steps, opts.replay, opts.ceiling_mode
    own, logged = f"{mode.value} replay", f"{ceiling.value} replay"
    grid = label_grid(n, max(opts.requested), opts.grid_points)
    rows, _ = _cells(_store(opts, log, ("no_oracle", "random"), tuple(grid)), runner, "label efficiency", progress)
    eff, n95_labels = label_efficiency(rows, n, grid, opts.requested)
    anchor = 8.0 if math.isnan(n95_labels) or n95_labels < 2 else n95_labels
    heads = sorted({max(2, round(anchor / 2 ** k)) for k in range(opts.headroom_points)})
    head_pcts = tuple(100.0 * h / n for h in heads)
    causal = ("random", "sparq", "uncertainty") + (("hindsight",) if ceiling is mode else ())
    rows_h, _ = _cells(_store(opts, log, causal, head_pcts), runner, "placement headroom", progress)
    rows_c = rows_h
    if ceiling is not mode:
        rows_c, _ = _cells(_store(opts, log, ("random", "hindsight"), head_pcts, ceiling), runner,
                           f"placement headroom (hindsight, {logged})", progress)
    low = min(opts.requested)
    store_a = _store(opts, log, ("random", "sparq", "uncertainty", "always"), (low,))
    _rows_a, queries_a = _cells(store_a, runner, "allocation", progress)
    queries_s = queries_a
    if ceiling is not mode:
        _, queries_s = _cells(_store(opts, log, ("sparq",), (low,), ceiling), runner, f"SPARQ's anatomy ({logged})",
                              progress)
    headroom = placement_headroom(rows_h, list(head_pcts), n, ceiling_rows=rows_c)
    return [made_by(eff, own),
            made_by(headroom, own if ceiling is mode else f"{own}; hindsight against random: {logged}, as "
                    "hindsight places its labels on the log's steps"),
            query_value(log),
            made_by(sparq_anatomy(queries_s, log, low), logged if ceiling is mode else
                    f"{logged}: the gain it reads is the log's at the steps SPARQ queried"),
            made_by(temporal_allocation(queries_a, n, low, opts.window), own),
            made_by(forgetting(store_a.load("curves").to_pylist(), queries_a, n, low), own)]


def _chosen_findings(opts: ExplainOptions, log: ReplayLog, runner: CellRunner, pool: TaskPool,
                     progress: ProgressCallback | None) -> list[Finding]:
    """The findings the options ask for: the scenarios, the interventions, the sweep."""
    low = min(opts.requested)
    findings = []
    replayed = tuple(k for k in opts.scenarios if k in SCENARIOS)
    if replayed:
        findings.append(made_by(scenario_finding(dataclasses.replace(opts, scenarios=replayed), runner, progress),
                                "logged replay of each scenario's own log"))
    if "e" in opts.scenarios:
        findings.append(stability_finding(load_base(campaigns_dir()), opts.out / "scenarios" / "e", low,
                                          tuple(opts.seeds), pool, progress))
    if opts.intervention_seeds:
        replayed_arms, _ = _cells(_store(opts, log, INTERVENTION_ARMS, (opts.intervention_budget,)), runner,
                                  "interventions (replay)", progress)
        findings.append(made_by(interventions_finding(log, opts.out / "interventions", opts.intervention_budget,
                                                      opts.intervention_seeds, pool, progress, replayed_arms),
                                f"online runs; the replay's view beside them: {opts.replay.value} replay"))
    if opts.sweep:
        findings.append(made_by(sweep_finding(opts.sweep, opts.out / "sweep", tuple(opts.seeds), runner,
                                              opts.eval_episodes, opts.sweep_ceiling, progress),
                                "logged replay of each point's own log (its ceiling search is non-causal)"))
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
