"""DuckDB over everything: one function that registers the views of ``analysis/views.sql`` on a connection.

Notebooks, the CLI and the tests all use :func:`connect`. The views read the Parquet files lazily, so dozens
of runs and millions of steps are queried without loading them. A view whose files do not exist yet is
created empty, with the schema of code, so that queries over it return no rows instead of failing.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import duckdb
import pyarrow as pa

from sparq_replay.log.schema import TABLES
from sparq_replay.replay.schema import RESULT_TABLES

VIEW_FILES = {"steps": "steps", "episodes": "episodes", "evals": "evals"}
RESULT_FILES = {"frontier": "frontier.parquet", "summary": "summary.parquet", "queries": "queries.parquet",
                "curves": "curves.parquet"}
#: The columns an empty ``summary`` view has (the table itself has a mean and CI per metric, built in code).
SUMMARY_KEYS = pa.schema([("policy", pa.string()), ("budget_pct", pa.float64()), ("causal", pa.bool_()),
                          ("seeds", pa.int64()), ("success_rate", pa.float64()), ("success_rate_ci_low", pa.float64()),
                          ("success_rate_ci_high", pa.float64()), ("pareto", pa.bool_())])


def analysis_dir() -> Path:
    """The SQL folder: the source tree's ``analysis/`` or, in an installed wheel, the packaged copy."""
    source = Path(__file__).resolve().parents[1] / "analysis"
    if (source / "views.sql").exists():
        return source
    return Path(str(resources.files("sparq_replay") / "analysis"))


def read_sql(name: str) -> str:
    """The text of ``analysis/<name>.sql``."""
    return (analysis_dir() / f"{name}.sql").read_text()


def _statements(sql: str) -> list[str]:
    out, buf = [], []
    for line in sql.splitlines():
        if line.strip().startswith("--"):
            continue
        buf.append(line)
        if line.rstrip().endswith(";"):
            out.append("\n".join(buf))
            buf = []
    return [s for s in out if s.strip()]


def _view_name(statement: str) -> str:
    return statement.split("VIEW", 1)[1].split()[0]


def _frontier_summaries(results: Path) -> list[Path]:
    """The summary tables of the frontier folders under ``results`` (a validation folder has a summary too)."""
    return sorted(p for p in results.glob("*/summary.parquet") if (p.parent / "frontier.parquet").exists())


def _has_files(runs: Path, results: Path, view: str) -> bool:
    if view == "runs":
        return any(runs.glob("*/manifest.json"))
    if view in VIEW_FILES:
        return any(runs.glob(f"*/{VIEW_FILES[view]}/*.parquet"))
    if view == "summary":
        return bool(_frontier_summaries(results))
    return any(results.glob(f"*/{RESULT_FILES[view]}"))


def holds_data(runs: Path | str, results: Path | str) -> bool:
    """Whether there is anything to query: a run under ``runs`` or a results table under ``results``."""
    runs, results = Path(runs), Path(results)
    return (runs.is_dir() and any(runs.glob("*/manifest.json"))) or (
        results.is_dir() and any(results.glob("*/*.parquet")))


def _empty(view: str) -> pa.Table:
    if view == "runs":
        return pa.table({"run_id": pa.array([], pa.string()), "policy": pa.array([], pa.string()),
                         "seed": pa.array([], pa.int64()), "status": pa.array([], pa.string())})
    schema = TABLES.get(view) or RESULT_TABLES.get(view) or SUMMARY_KEYS
    if view in RESULT_FILES:
        schema = schema.append(pa.field("frontier_id", pa.string()))
    return schema.empty_table()


def connect(runs: Path | str = "runs", results: Path | str = "results",
            con: duckdb.DuckDBPyConnection | None = None) -> duckdb.DuckDBPyConnection:
    """A DuckDB connection with the views ``runs``, ``steps``, ``episodes``, ``evals``, ``frontier``,
    ``summary``, ``queries`` and ``curves`` over every run under ``runs`` and every results folder under ``results``."""
    con = con or duckdb.connect()
    runs, results = Path(runs).resolve(), Path(results).resolve()
    summaries = "[" + ", ".join("'" + p.as_posix().replace("'", "''") + "'" for p in _frontier_summaries(results)) + "]"
    sql = (read_sql("views").replace("{runs}", runs.as_posix()).replace("{results}", results.as_posix())
           .replace("{frontier_summaries}", summaries))
    for statement in _statements(sql):
        view = _view_name(statement)
        if _has_files(runs, results, view):
            con.execute(statement)
        else:
            con.register(f"_empty_{view}", _empty(view))
            con.execute(f"CREATE OR REPLACE VIEW {view} AS SELECT * FROM _empty_{view}")
    return con
