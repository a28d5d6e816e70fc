"""Running a validation: the replay cells (one frontier folder per replay mode), the online runs, the tables
and the report. Every part resumes: finished cells and complete online runs are never recomputed."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.log import lock
from sparq_replay.log.integrity import FolderRecords
from sparq_replay.log.record import claim
from sparq_replay.online.runs import online_evals, run_online
from sparq_replay.replay.frontier import FrontierStore, run_frontier, validate_budgets
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.validate.analysis import (
    ComparisonRow,
    PartRow,
    RankRow,
    compare,
    decompose,
    outcomes,
    ranks,
    source_name,
)
from sparq_replay.validate.plan import ValidationPlan, ValidationSettings, default_folder
from sparq_replay.validate.report import write_validation_report

RECORD = "validation.json"

#: (label, done, total) -> None: one progress line per part ("replay own", "online runs").
ProgressCallback = Callable[[str, int, int], None]


@dataclass(frozen=True)
class ValidationResult:
    """What a validation wrote and found."""

    folder: Path
    comparison: list[ComparisonRow]
    ranks: list[RankRow]
    decomposition: list[PartRow]
    paths: dict[str, Path]


def plan_validation(log: Path | None, runs_root: Path, results: Path, out: Path | None, policies: tuple[str, ...],
                    budgets: tuple[float, ...], seeds: int | tuple[int, ...],
                    settings: ValidationSettings | None = None) -> tuple[ValidationPlan, ReplayLog, Path]:
    """What ``sparq-replay validate`` asks, checked: the plan, the log, and the folder (``out``, or
    ``validate-<log run>`` under ``results``)."""
    validate_budgets(budgets)
    log_dir, replay_log = resolve_log(log, runs_root)
    plan = ValidationPlan.for_log(log_dir, replay_log, policies, budgets, seeds, settings or ValidationSettings())
    return plan, replay_log, out or default_folder(replay_log.run.manifest.run_id, results)


def validate(plan: ValidationPlan, log: ReplayLog, folder: Path, runner: CellRunner, pool: TaskPool,
             on_progress: ProgressCallback | None = None, force: bool = False) -> ValidationResult:
    """Run what is missing (cells by ``runner``, online runs on ``pool``), then compare, rank, decompose and
    report."""
    folder = Path(folder)
    lock.acquire(lock.folder_lock(folder), f"validation folder {folder}")
    claim(folder, RECORD, plan.settings(), ("log_run_id", "sparq_tuning", "last_k"), force, "a validation")
    report = on_progress or (lambda label, done, total: None)
    curves: list[dict[str, Any]] = []
    for mode in plan.replays:
        label = f"replay {mode}"
        cells = plan.frontier_plan(log, mode)
        if not cells.policies:
            continue
        store = FrontierStore(folder / f"replay-{mode}", cells, log, force=force)
        run_frontier(store, runner, lambda done, total, _spec, label=label: report(label, done, total))
        for r in store.load("curves").to_pylist():
            curves.append({**r, "source": source_name("replay", mode)})
    runs = plan.online_runs(log, folder.resolve())  # absolute: a task's working folder may differ
    run_online(runs, pool, lambda done, total, _run: report("online runs", done, total))
    for r in online_evals(runs):
        curves.append({**r, "source": source_name("online", r["arm"])})
    rows = outcomes(curves, plan.last_k)
    comparison = compare(rows, plan.replays, plan.cubes, plan.policies, plan.budgets)
    rank_rows = ranks(comparison)
    parts = decompose(rows, plan.replays, plan.cubes, plan.policies, plan.budgets)
    keep = ("source", "policy", "budget_pct", "seed", "step", "success_rate")
    records = FolderRecords(folder)
    records.write(folder / "curves.parquet", pa.Table.from_pylist([{k: c[k] for k in keep} for c in curves]))
    records.write(folder / "validation.parquet", pa.Table.from_pylist(rows))
    records.write(folder / "summary.parquet", pa.Table.from_pylist(comparison))
    records.write(folder / "ranks.parquet", pa.Table.from_pylist(rank_rows))
    records.write(folder / "decomposition.parquet", pa.Table.from_pylist(parts))
    paths = write_validation_report(folder, plan, rows, curves, comparison, rank_rows, parts)
    return ValidationResult(folder, comparison, rank_rows, parts, paths)
