"""Query results out: a rich table, CSV, JSON or Parquet (files written atomically, never overwritten)."""

from __future__ import annotations

import io
import json
from enum import StrEnum
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
from rich.table import Table

from sparq_replay.log.atomic import atomic_path, write_parquet

MAX_TABLE_ROWS = 200


def _table(table: pa.Table) -> Table:
    t = Table(caption=f"{table.num_rows} rows" + (f" (first {MAX_TABLE_ROWS} shown)" if table.num_rows > MAX_TABLE_ROWS else ""))
    for name in table.column_names:
        t.add_column(name)
    for row in table.slice(0, MAX_TABLE_ROWS).to_pylist():
        t.add_row(*("NULL" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
    return t


def _flat(table: pa.Table) -> pa.Table:
    """Nested columns (lists, structs, maps) as JSON text: CSV has no nesting."""
    cols = []
    for col in table.columns:
        if pa.types.is_nested(col.type):
            col = pa.array([None if v is None else json.dumps(v, default=str) for v in col.to_pylist()], pa.string())
        cols.append(col)
    return pa.Table.from_arrays(cols, names=table.column_names)


#: What ``sparq-replay sql`` writes: a terminal table, CSV, JSON, or Parquet (to a file only).
class SqlFormat(StrEnum):
    """What ``sparq-replay sql`` writes."""

    TABLE = "table"
    CSV = "csv"
    JSON = "json"
    PARQUET = "parquet"


SQL_FORMATS = tuple(f.value for f in SqlFormat)


def write_result(table: pa.Table, fmt: str, output: Path | None) -> object | None:
    """Render ``table`` as ``fmt``; to ``output`` if given (returns None), else returns what to print."""
    if fmt == "parquet":
        assert output is not None
        write_parquet(output, table)
        return None
    if fmt == "table":
        rendered: object = _table(table)
        if output is None:
            return rendered
        buf = io.StringIO()
        from rich.console import Console

        Console(file=buf, width=200).print(rendered)
        text = buf.getvalue()
    elif fmt == "csv":
        sink = io.BytesIO()
        pacsv.write_csv(_flat(table), sink)
        text = sink.getvalue().decode()
    else:
        text = json.dumps(table.to_pylist(), default=str, indent=1) + "\n"
    if output is None:
        return text
    with atomic_path(output) as tmp:
        tmp.write_text(text)
    return None
