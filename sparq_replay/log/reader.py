"""Reading a run back: the manifest checked, each table as one pyarrow table with the schema of code."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.errors import SparqError
from sparq_replay.log.integrity import IntegrityError, verify
from sparq_replay.log.manifest import Manifest, ManifestError
from sparq_replay.log.schema import TABLES, version_1


class LogError(SparqError):
    """A log cannot be read as a sparq-replay run; the message names the problem in one line."""


@dataclass(frozen=True)
class RunLog:
    """One run directory with its validated manifest."""

    path: Path
    manifest: Manifest

    def files(self, table: str) -> list[Path]:
        """The Parquet files holding ``table``, in step order."""
        return sorted((self.path / table).glob("*.parquet"))

    def read(self, table: str) -> pa.Table:
        """All rows of ``table``, checked against the schema of code."""
        schema = TABLES[table]
        files = self.files(table)
        if not files:
            return schema.empty_table()
        for f in files:  # a run written before checksums existed has no records: read unverified
            try:
                verify(f, self.manifest.files.get(f"{table}/{f.name}") if self.manifest.files else None)
            except IntegrityError as err:
                raise LogError(str(err)) from err
            if self.manifest.files and f"{table}/{f.name}" not in self.manifest.files:
                raise LogError(f"{f}: not in the run's manifest (a file no writer committed)")
        try:
            parts = [pq.read_table(f) for f in files]
        except (OSError, pa.ArrowInvalid) as err:
            raise LogError(f"corrupt Parquet in {self.path / table}: {err}") from err
        old = version_1(table)
        for k, (f, part) in enumerate(zip(files, parts, strict=True)):
            if self.manifest.schema_version == 1 and part.schema.equals(old, check_metadata=False):
                parts[k] = _upgrade(part, schema)
            elif not part.schema.equals(schema, check_metadata=False):
                raise LogError(f"{f} does not match the {table} schema of version {self.manifest.schema_version}")
        return pa.concat_tables(parts).cast(schema)


def _upgrade(part: pa.Table, schema: pa.Schema) -> pa.Table:
    """A version-1 table in the current schema: the columns it lacks are nulls."""
    return pa.table([part.column(f.name) if f.name in part.column_names else pa.nulls(part.num_rows, f.type)
                     for f in schema], schema=schema)


def open_run(path: Path, require_complete: bool = False) -> RunLog:
    """Open a run directory, checking its manifest (and, if asked, that it is complete)."""
    path = Path(path)
    try:
        manifest = Manifest.load(path)
    except ManifestError as err:
        raise LogError(str(err)) from err
    if require_complete and manifest.status != "complete":
        raise LogError(f"run {path} is {manifest.status}, not complete")
    return RunLog(path, manifest)


def list_runs(root: Path) -> list[RunLog]:
    """Every readable run under ``root``, oldest first; unreadable folders are skipped."""
    runs = []
    for child in sorted(Path(root).glob("*")):
        if (child / "manifest.json").exists():
            try:
                runs.append(open_run(child))
            except LogError:
                continue
    return sorted(runs, key=lambda r: r.manifest.created)
