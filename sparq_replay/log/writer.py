"""Chunked, crash-safe writing of a run's tables, and compaction when the run completes.

Rows are buffered in memory and flushed as one Parquet file per table per chunk
(``<table>/chunk-<first step>.parquet``), each written atomically: a crash loses at most the unflushed chunk
and never leaves a half-written file. On completion, :meth:`RunWriter.compact` rewrites each table's chunks
into ``<table>/part-0000.parquet`` with large row groups (DuckDB reads row groups under ~5,000 rows 5-10x
slower), swapping directories so that a reader never sees a chunk and its compacted copy together.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sparq_replay import faults
from sparq_replay.log.atomic import fsync_dir
from sparq_replay.log.integrity import FileRecord, write_recorded
from sparq_replay.log.schema import TABLES

CHUNK_GLOB = "chunk-*.parquet"


def chunk_name(first_step: int) -> str:
    """File name of the chunk that starts at ``first_step``."""
    return f"chunk-{first_step:012d}.parquet"


def chunk_start(path: Path) -> int:
    """The first step of a chunk file, from its name (the rows carry their own step column too)."""
    return int(path.stem.split("-")[1])


def _before(name: str, table: pa.Table, step: int) -> pa.Table:
    """The rows of ``table`` that belong before step ``step``: steps before it, episodes that ended before it,
    evaluations taken before it (one taken at ``step`` is taken again by the resumed run)."""
    if name == "steps":
        mask = pc.less(table["step"], step)
    elif name == "episodes":
        mask = pc.less_equal(pc.add(table["start_step"], table["length"]), step)
    else:
        mask = pc.less(table["step"], step)
    return table.filter(mask)


class RunWriter:
    """Buffers the rows of every table of one run and flushes them chunk by chunk."""

    def __init__(self, run_dir: Path, row_group_rows: int = 100_000) -> None:
        self.run_dir = Path(run_dir)
        self.row_group_rows = row_group_rows
        self.buffers: dict[str, list[dict[str, Any]]] = {name: [] for name in TABLES}
        self._columns = {name: set(schema.names) for name, schema in TABLES.items()}
        self.rows_written: dict[str, int] = {name: self._count(name) for name in TABLES}
        self.files: dict[str, dict[str, Any]] = {}
        """Checksum records of the committed files, by path relative to the run (the manifest's ``files``)."""
        for name in TABLES:
            (self.run_dir / name).mkdir(parents=True, exist_ok=True)

    def add(self, table: str, row: dict[str, Any]) -> None:
        """Buffer one row of ``table``; a key the schema lacks, or a column the row lacks, is an error here
        (``pa.Table.from_pylist`` would silently drop the one and fill the other with nulls)."""
        if row.keys() != self._columns[table]:
            extra = sorted(row.keys() - self._columns[table])
            missing = sorted(self._columns[table] - row.keys())
            raise ValueError(f"{table} row does not match its schema: unknown {extra}, missing {missing}")
        self.buffers[table].append(row)

    def pending(self, table: str = "steps") -> int:
        """Rows buffered and not yet flushed."""
        return len(self.buffers[table])

    def flush(self, chunk_first_step: int) -> None:
        """Write every buffered row as the chunk starting at ``chunk_first_step`` (atomic per file)."""
        for name, rows in self.buffers.items():
            if not rows:
                continue
            table = pa.Table.from_pylist(rows, schema=TABLES[name])
            rel = f"{name}/{chunk_name(chunk_first_step)}"
            self.files[rel] = write_recorded(self.run_dir / rel, table, self.row_group_rows).to_dict()
            self.rows_written[name] += len(rows)
            rows.clear()

    def recover_compaction(self) -> None:
        """Undo a compaction that a crash cut short, back to the recorded chunks. Cut between its two renames,
        a table's folder is missing and its chunks wait under ``.<table>.retired``; cut after them, a part file
        may exist that the manifest does not record yet: it was written whole (atomically) by this run's last
        compaction, so it is recorded now."""
        for name in TABLES:
            folder = self.run_dir / name
            retired, staging = self.run_dir / f".{name}.retired", self.run_dir / f".{name}.compact"
            if retired.exists():
                if folder.exists():
                    shutil.rmtree(folder)
                retired.rename(folder)
                self.files = {k: v for k, v in self.files.items() if not k.startswith(f"{name}/part-")}
            shutil.rmtree(staging, ignore_errors=True)
            folder.mkdir(parents=True, exist_ok=True)
            for part in sorted(folder.glob("part-*.parquet")):
                rel = f"{name}/{part.name}"
                if rel not in self.files:
                    data = part.read_bytes()
                    self.files[rel] = FileRecord.of(data, pq.ParquetFile(part).metadata.num_rows).to_dict()
            self.files = {k: v for k, v in self.files.items()
                          if not k.startswith(f"{name}/") or (self.run_dir / k).exists()}
        fsync_dir(self.run_dir)

    def truncate_from(self, step: int) -> None:
        """Drop every row past the checkpoint a resume restarts from (``step``): chunks that start at or after it
        go, and any other file holding such rows (an evaluation taken at ``step`` itself, a part file left by a
        compaction cut short) is rewritten without them. What a resume makes again is then never doubled."""
        for name in TABLES:
            for path in sorted((self.run_dir / name).glob("*.parquet")):
                rel = f"{name}/{path.name}"
                if path.name.startswith("chunk-") and chunk_start(path) >= step:
                    path.unlink()
                    self.files.pop(rel, None)
                    continue
                table = pq.read_table(path, schema=TABLES[name])
                keep = _before(name, table, step)
                if keep.num_rows == table.num_rows:
                    continue
                if keep.num_rows == 0:
                    path.unlink()
                    self.files.pop(rel, None)
                else:
                    self.files[rel] = write_recorded(path, keep, self.row_group_rows).to_dict()
            self.rows_written[name] = self._count(name)

    def compact(self) -> None:
        """Merge each table's chunks into one file with large row groups; a no-op for an empty table."""
        for name, schema in TABLES.items():
            folder = self.run_dir / name
            chunks = sorted(folder.glob(CHUNK_GLOB))
            if not chunks:
                continue
            merged = pa.concat_tables([pq.read_table(p, schema=schema) for p in chunks])
            staging = self.run_dir / f".{name}.compact"
            shutil.rmtree(staging, ignore_errors=True)
            staging.mkdir()
            for old in folder.glob("part-*.parquet"):  # earlier compactions (none in a normal run)
                merged = pa.concat_tables([pq.read_table(old, schema=schema), merged])
            record = write_recorded(staging / "part-0000.parquet", merged, self.row_group_rows)
            retired = self.run_dir / f".{name}.retired"
            shutil.rmtree(retired, ignore_errors=True)
            faults.point("compact-before-swap")
            folder.rename(retired)
            faults.point("compact-mid-swap")
            staging.rename(folder)
            fsync_dir(self.run_dir)
            shutil.rmtree(retired)
            self.files = {k: v for k, v in self.files.items() if not k.startswith(f"{name}/")}
            self.files[f"{name}/part-0000.parquet"] = record.to_dict()

    def _count(self, name: str) -> int:
        folder = self.run_dir / name
        if not folder.exists():
            return 0
        return sum(pq.ParquetFile(p).metadata.num_rows for p in folder.glob("*.parquet"))
