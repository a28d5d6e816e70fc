"""One-line summaries of runs, read with DuckDB straight over the Parquet log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import duckdb

from sparq_replay.log.reader import open_run


@dataclass(frozen=True)
class RunSummary:
    """What ``sparq-replay runs`` shows for one run."""

    run_id: str
    status: str
    steps_done: int
    steps_target: int
    train_success: float
    eval_success: float | None
    queries: int


def run_summary(run_dir: Path) -> RunSummary:
    """Summarise one run: training success over episodes, the last held-out evaluation, queries used."""
    run = open_run(run_dir)
    m = run.manifest
    con = duckdb.connect()
    train, queries, eval_success = 0.0, 0, None
    ep_files = [str(p) for p in run.files("episodes")]
    if ep_files:
        train = con.execute("SELECT coalesce(avg(success::INT), 0) FROM read_parquet(?)", [ep_files]).fetchone()[0]
    step_files = [str(p) for p in run.files("steps")]
    if step_files:
        queries = con.execute("SELECT count(*) FILTER (WHERE queried) FROM read_parquet(?)", [step_files]).fetchone()[0]
    eval_files = [str(p) for p in run.files("evals")]
    if eval_files:
        row = con.execute("SELECT success_rate FROM read_parquet(?) ORDER BY step DESC LIMIT 1", [eval_files]).fetchone()
        eval_success = None if row is None else float(row[0])
    con.close()
    return RunSummary(m.run_id, m.status, m.steps_done, m.steps_target, float(train), eval_success, int(queries))
