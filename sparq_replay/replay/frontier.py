"""The frontier: the grid of cells over policies x budgets x seeds, resumable, with statistics and the front.

Layout of a results folder::

    frontier.json            what was asked: the log, budgets, policies, seeds, settings
    cells/<cell>.<table>.parquet   each finished cell's rows, written atomically (frontier row last)
    frontier.parquet         one row per cell          queries.parquet   the chosen steps of every cell
    curves.parquet           evaluation curve per cell summary.parquet   per (policy, budget): mean and CI
    frontier.html/.png/.svg  the chart

A cell whose ``frontier`` file exists is finished and is never recomputed: an interrupted frontier resumes
where it stopped and ends with the same tables.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from sparq_replay import numerics
from sparq_replay.attempts.model import NEIGHBOURS as MIN_ATTEMPT_DRAWS
from sparq_replay.config import DEFAULT_EVAL_EPISODES, budget_problem, settings_diff, to_dict
from sparq_replay.log import lock
from sparq_replay.log.atomic import write_json
from sparq_replay.log.manifest import now
from sparq_replay.replay.cell import DEFAULT_ATTEMPT_DRAWS, REPLAY_VERSION, CellResult, CellSpec
from sparq_replay.replay.cell_store import CELLS, CellStore, CellStoreError, run_unfinished_cells
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.schema import RESULT_TABLES
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.replay.terms import BUDGET_FREE, DEFAULT_POLICIES, FrontierError, ReplayMode
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import MIN_SEEDS_FOR_CI, WILSON, grouped, pareto_mask, summary_interval

RECORD = "frontier.json"
"""A results folder's record of what was asked (read only by :func:`read_record`)."""
RESULTS_ROOT = Path("results")
#: The record's settings that a reused folder must share. The cells' ids carry the rest (evaluations, held-out
#: cubes, SPARQ's tuning, policies, budgets, seeds), so cells of other such settings sit side by side in one folder
#: and a command's tables hold its own plan's cells only.
COMPARED = ("log_run_id", "replay", "replay_version", "numerics")
DEFAULT_REPLAY = ReplayMode.CHAIN
"""What ``frontier`` replays unless told: the chain (its error map: docs/results/chain.md)."""
#: What a record without a setting holds: the defaults of the releases that did not write it.
OLD_DEFAULTS = {"replay": "logged", "replay_version": 1, "numerics": numerics.UNRECORDED}


@dataclass(frozen=True)
class CellOptions:
    """What every cell of a frontier carries beside its policy, budget and seed."""

    curve_points: int = 4
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    sparq_tuning: str = "rate"
    replay: ReplayMode = DEFAULT_REPLAY
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS


@dataclass(frozen=True)
class FrontierPlan:
    """What a frontier computes."""

    log: str
    budgets: tuple[float, ...]
    policies: tuple[str, ...]
    seeds: tuple[int, ...]
    curve_points: int = 4
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    sparq_tuning: str = "rate"
    replay: ReplayMode = ReplayMode.LOGGED
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS
    """The ``chain`` mode's attempt model: the physics draws it is fitted on (recorded in chain mode only)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "replay", ReplayMode(self.replay))  # a record's or a caller's string, as the mode

    def cells(self) -> list[CellSpec]:
        """Every cell; a budget-free policy (``no_oracle``) gets one cell per seed, at budget 0."""
        out = []
        for policy in self.policies:
            budgets = (0.0,) if policy in BUDGET_FREE else self.budgets
            for b in budgets:
                for s in self.seeds:
                    out.append(CellSpec(policy, b, s, self.log, self.curve_points, self.eval_episodes,
                                        self.sparq_tuning, self.replay, attempt_draws=self.attempt_draws))
        return out

    def settings(self) -> JsonObject:
        d = to_dict(self)
        d.pop("log")
        if self.replay is not ReplayMode.CHAIN:
            d.pop("attempt_draws")
        return d

    @classmethod
    def for_log(cls, log_dir: Path, log: ReplayLog, budgets: tuple[float, ...], policies: tuple[str, ...],
                seeds: int | tuple[int, ...], cells: CellOptions = CellOptions()) -> FrontierPlan:
        """The plan over a log with the seeds given, or that many seeds per cell: s0, s0 + 1, ... from the log's
        own seed s0."""
        return cls(str(Path(log_dir).resolve()), budgets, policies, resolve_seeds(log.run.manifest.seed, seeds),
                   cells.curve_points, cells.eval_episodes, cells.sparq_tuning, ReplayMode(cells.replay),
                   cells.attempt_draws)


def seeds_from(first: int, count: int) -> tuple[int, ...]:
    """``count`` consecutive seeds from ``first``."""
    return tuple(first + k for k in range(count))


def resolve_seeds(first: int, seeds: int | tuple[int, ...]) -> tuple[int, ...]:
    """The seeds asked: a tuple as given, or a count of consecutive seeds from ``first`` (a log's own seed)."""
    if isinstance(seeds, int):
        if seeds < 1:
            raise FrontierError(f"give at least one seed, got {seeds}")
        return seeds_from(first, seeds)
    if not seeds:
        raise FrontierError("give at least one seed")
    return tuple(seeds)


def default_folder(run_id: str, root: Path = RESULTS_ROOT, replay: ReplayMode = DEFAULT_REPLAY) -> Path:
    """Where a frontier over run ``run_id`` in replay mode ``replay`` goes unless told otherwise: one folder per
    mode (``frontier-<run>`` for the default mode, ``frontier-<run>-<mode>`` for another), so that a mode's cells
    are never mixed with another's."""
    suffix = "" if ReplayMode(replay) is DEFAULT_REPLAY else f"-{ReplayMode(replay).value}"
    return Path(root) / f"frontier-{run_id}{suffix}"


def policies_for(replay: ReplayMode, asked: tuple[str, ...] | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The policies a frontier in mode ``replay`` replays and the registered ones it leaves out: ``asked``, or the
    registered default set (less, in a chain, the non-causal ones: they place their queries on the log's steps,
    which a chain does not walk). A non-causal policy asked for explicitly in a chain is refused here, before
    anything is computed (:class:`FrontierError`)."""
    from sparq_replay.querying.registry import is_causal, resolve

    chain = ReplayMode(replay).walks_chain
    if asked is None:
        kept = tuple(p for p in DEFAULT_POLICIES if is_causal(p) or not chain)
        return kept, tuple(p for p in DEFAULT_POLICIES if p not in kept)
    for p in asked:
        resolve(p)
    refused = [p for p in asked if chain and not is_causal(p)]
    if refused:
        raise FrontierError(f"`replay` {ReplayMode(replay).value} cannot replay {', '.join(refused)}: not causal (it "
                            "places its queries on the log's steps, which a chain does not walk); replay it with "
                            "`replay` logged")
    return asked, ()


def read_record(folder: Path) -> JsonObject:
    """The ``frontier.json`` of a results folder; :class:`FrontierError` if there is none or it is unreadable."""
    meta = Path(folder) / RECORD
    if not meta.is_file():
        raise FrontierError(f"{folder} is not a frontier results folder (no {RECORD})")
    try:
        record = json.loads(meta.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FrontierError(f"{meta} is unreadable: {err}") from err
    if not isinstance(record, dict):
        raise FrontierError(f"{meta} is not a JSON object")
    return record


def validate_budgets(budgets: tuple[float, ...]) -> tuple[float, ...]:
    """Budgets must be numbers in (0, 100], without duplicates."""
    if not budgets:
        raise FrontierError("give at least one budget")
    for b in budgets:
        if problem := budget_problem(b, mapped=True):
            raise FrontierError(problem)
    if len(set(budgets)) != len(budgets):
        raise FrontierError(f"duplicate budgets in {','.join(f'{b:g}' for b in budgets)}")
    return budgets


@dataclass(frozen=True)
class FrontierRequest:
    """What ``sparq-replay frontier`` asks of a replayed frontier, before it is checked."""

    budgets: tuple[float, ...]
    policies: tuple[str, ...] | None = None
    """None: the replay mode's default set (:func:`policies_for`)."""
    seeds: int | tuple[int, ...] = 10
    log: Path | None = None
    """None: the newest no_oracle run under ``runs_root``."""
    runs_root: Path = Path("runs")
    results: Path = RESULTS_ROOT
    out: Path | None = None
    """None: :func:`default_folder` under ``results``."""
    force: bool = False
    cells: CellOptions = CellOptions()


def plan_frontier(request: FrontierRequest) -> FrontierStore:
    """A frontier request checked and opened: the log, the plan and its results folder. Everything a cell would
    refuse is refused here."""
    r, c = request, request.cells
    validate_budgets(r.budgets)
    policies, _ = policies_for(c.replay, r.policies)
    log_dir, replay_log = resolve_log(r.log, r.runs_root)
    if c.curve_points < 1 or c.eval_episodes < 1:
        raise FrontierError("`curve_points` and `eval_episodes` must be >= 1")
    replay = ReplayMode(c.replay)
    replay.check(replay_log)
    if c.attempt_draws != DEFAULT_ATTEMPT_DRAWS and replay is not ReplayMode.CHAIN:
        raise FrontierError(f"`attempt_draws` is the chain's attempt model's; `replay` {replay.value} has none")
    if c.attempt_draws < MIN_ATTEMPT_DRAWS:
        raise FrontierError(f"`attempt_draws` must be at least {MIN_ATTEMPT_DRAWS}, got {c.attempt_draws}")
    plan = FrontierPlan.for_log(log_dir, replay_log, r.budgets, policies, r.seeds, c)
    folder = r.out or default_folder(replay_log.run.manifest.run_id, r.results, replay)
    return FrontierStore(folder, plan, replay_log, force=r.force)


def mismatch_message(folder: Path, old: dict[str, Any], differ: list[str]) -> str:
    """Why a results folder is refused, and what continues it: the replay mode it holds, or another folder."""
    held = old.get("replay", OLD_DEFAULTS["replay"])
    if any(d.startswith("replay:") for d in differ):
        return (f"{folder} holds a {held!r} replay ({'; '.join(differ)}): continue it with `replay` {held}, or "
                "give another `out` (`force` replaces it)")
    return (f"{folder} holds a frontier of other settings ({'; '.join(differ)}); give another `out` (`force` "
            "replaces it)")


class FrontierStore:
    """The results folder: plan record, finished cells, assembled tables."""

    def __init__(self, folder: Path, plan: FrontierPlan, log: ReplayLog, force: bool = False,
                 record: bool = True) -> None:
        self.folder = Path(folder)
        self.plan = plan
        self.log_run_id = log.run.manifest.run_id
        # One writer per results folder, held while this store lives (released with the process at the latest).
        lock.acquire(lock.folder_lock(self.folder), f"results folder {self.folder}")
        record_data = {"log": plan.log, "log_run_id": log.run.manifest.run_id, **plan.settings(),
                       "replay_version": REPLAY_VERSION, "numerics": numerics.numerics_label(numerics.here())}
        meta = self.folder / RECORD
        if meta.exists():
            old = read_record(self.folder)
            differ = settings_diff({k: old.get(k, OLD_DEFAULTS.get(k)) for k in COMPARED},
                                   {k: record_data[k] for k in COMPARED})
            if differ and not force:
                raise FrontierError(mismatch_message(self.folder, old, differ))
            if force:  # the folder replaced, whatever it held
                self._clear()
        self.cells = CellStore(self.folder)
        self.records = self.cells.records
        if record or not meta.exists():  # a guest plan (the explainer's) adds cells, not its own record
            write_json(meta, {**record_data, "updated": now()})

    def _clear(self) -> None:
        """Remove what the folder holds of an earlier frontier (``--force``): its record, cells and tables."""
        for name in (RECORD, "checksums.json", *(f"{t}.parquet" for t in (*RESULT_TABLES, "summary"))):
            (self.folder / name).unlink(missing_ok=True)
        shutil.rmtree(self.folder / CELLS, ignore_errors=True)

    def finished(self, spec: CellSpec) -> bool:
        return self.cells.finished(spec)

    def save_cell(self, spec: CellSpec, result: CellResult) -> None:
        self.cells.save(spec, result)

    def load(self, table: str) -> pa.Table:
        """One table of the plan's finished cells."""
        try:
            return self.cells.load(self.plan.cells(), table)
        except CellStoreError as err:
            raise FrontierError(str(err)) from err

    def assemble(self) -> tuple[pa.Table, pa.Table]:
        """Write frontier/queries/curves/summary tables of all finished planned cells; returns (frontier, summary)."""
        frontier = self.load("frontier")
        for name in ("queries", "curves"):
            self.records.write(self.folder / f"{name}.parquet", self.load(name))
        self.records.write(self.folder / "frontier.parquet", frontier)
        summary = summarise(frontier, self.plan.replay)
        self.records.write(self.folder / "summary.parquet", summary)
        return frontier, summary


SUMMARY_METRICS = ("success_rate", "budget_pct_steps", "budget_pct_episode", "cost_adj_return",
                   "queries_per_success", "final_dist_median", "final_dist_mad", "action_gap")


#: A chain cell's trust figure (:class:`~sparq_replay.replay.chain.Trust`): its mean over a point's seeds.
TRUST_METRICS = ("boundary_share", "unsure_share")


def summarise(frontier: pa.Table, replay: ReplayMode | None = None) -> pa.Table:
    """Per (policy, budget): mean and 95 % interval over seeds of each metric
    (:func:`~sparq_replay.stats.intervals.summary_interval`: Wilson over seeds for success, named in ``ci_method``;
    Student's t for the others), the chain's trust figure
    (mean over seeds), the replay mode that made the cells (None: online runs), and the Pareto front."""
    out = []
    for (budget, policy), cells in grouped(frontier.to_pylist(), ("budget_pct", "policy")):
        s: dict[str, Any] = {"policy": policy, "budget_pct": budget, "causal": cells[0]["causal"],
                             "seeds": len(cells), "ci_reliable": len(cells) >= MIN_SEEDS_FOR_CI,
                             "replay": None if replay is None else ReplayMode(replay).value}
        for m in SUMMARY_METRICS:
            mean, lo, hi = summary_interval(m, [c.get(m, math.nan) for c in cells])  # online cells: no action gap
            s[m], s[f"{m}_ci_low"], s[f"{m}_ci_high"] = mean, lo, hi
        for m in TRUST_METRICS:
            values = [c[m] for c in cells if c.get(m) is not None and not math.isnan(c[m])]
            s[m] = sum(values) / len(values) if values else math.nan
        s["ci_method"] = WILSON  # of success (the other columns: t)
        out.append(s)
    causal = [s for s in out if s["causal"]]
    mask = pareto_mask([s["budget_pct_steps"] for s in causal], [s["success_rate"] for s in causal])
    front = {(s["policy"], s["budget_pct"]) for s, m in zip(causal, mask, strict=True) if m}
    for s in out:
        s["pareto"] = (s["policy"], s["budget_pct"]) in front
    return pa.Table.from_pylist(out)


def run_unfinished(store: FrontierStore, runner: CellRunner,
                   on_progress: Callable[[int, int, CellSpec | None], None] | None = None) -> None:
    """Run every unfinished cell of the store's plan, saving each as it finishes."""
    run_unfinished_cells(store.cells, runner, store.plan.cells(), on_progress)


def run_frontier(store: FrontierStore, runner: CellRunner,
                 on_progress: Callable[[int, int, CellSpec | None], None] | None = None) -> tuple[pa.Table, pa.Table]:
    """Run every unfinished cell of the plan, then assemble the tables; returns (frontier, summary)."""
    run_unfinished(store, runner, on_progress)
    return store.assemble()
