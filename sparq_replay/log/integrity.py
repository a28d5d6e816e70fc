"""Checksums: every Parquet file a run or a results folder commits is recorded with its byte size, row count and
a BLAKE2b digest, computed from the bytes written; every reader verifies what it reads against the record.

A run keeps its records in ``manifest.json`` (``files``); a results folder in ``checksums.json``. A mismatch is a
one-line :class:`IntegrityError` naming the file. Files written before records existed have none and are read
unverified (``sparq-replay check`` says so).
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.errors import SparqError
from sparq_replay.log.atomic import atomic_path, write_json
from sparq_replay.rows import JsonObject

CHECKSUMS = "checksums.json"


class IntegrityError(SparqError):
    """A file differs from its record (or cannot be checked); the message names it in one line."""


def digest(data: bytes) -> str:
    return hashlib.blake2b(data, digest_size=16).hexdigest()


def parquet_bytes(table: pa.Table, row_group_rows: int = 100_000) -> bytes:
    """The bytes of ``table`` as a Parquet file (zstd, row groups of ``row_group_rows``)."""
    sink = io.BytesIO()
    pq.write_table(table, sink, compression="zstd", row_group_size=row_group_rows)
    return sink.getvalue()


@dataclass(frozen=True)
class FileRecord:
    bytes: int
    rows: int
    blake2b: str

    @classmethod
    def of(cls, data: bytes, rows: int) -> FileRecord:
        return cls(len(data), rows, digest(data))

    def to_dict(self) -> JsonObject:
        return {"bytes": self.bytes, "rows": self.rows, "blake2b": self.blake2b}


def write_recorded(target: Path, table: pa.Table, row_group_rows: int = 100_000) -> FileRecord:
    """Write ``table`` atomically and return the record of exactly the bytes written."""
    data = parquet_bytes(table, row_group_rows)
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return FileRecord.of(data, table.num_rows)


def check_file(path: Path, record: dict[str, Any] | None) -> str | None:
    """What is wrong with ``path`` against its record (None if sound or unrecorded)."""
    if record is None:
        return None
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        return f"{path}: unreadable ({err.strerror or err})"
    if len(data) != record["bytes"]:
        return f"{path}: {len(data)} bytes, recorded {record['bytes']} (truncated or changed after it was written)"
    if digest(data) != record["blake2b"]:
        return f"{path}: checksum mismatch (the file changed after it was written)"
    return None


def verify(path: Path, record: dict[str, Any] | None) -> None:
    """Raise :class:`IntegrityError` if ``path`` differs from its record."""
    problem = check_file(path, record)
    if problem:
        raise IntegrityError(problem)


class FolderRecords:
    """The ``checksums.json`` of a results folder (one writer per folder, see ``log/lock.py``)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / CHECKSUMS
        self.records: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            try:
                self.records = json.loads(self.path.read_text())
            except (OSError, json.JSONDecodeError) as err:
                raise IntegrityError(f"{self.path} is unreadable: {err}") from err

    def key(self, path: Path) -> str:
        return str(Path(path).relative_to(self.folder))

    def add(self, path: Path, record: FileRecord) -> None:
        self.records[self.key(path)] = record.to_dict()

    def save(self) -> None:
        write_json(self.path, self.records)

    def get(self, path: Path) -> JsonObject | None:
        return self.records.get(self.key(path))

    def write(self, path: Path, table: pa.Table) -> None:
        """Record, save the record, then write: a file on disk always has its record."""
        data = parquet_bytes(table)
        self.records[self.key(path)] = FileRecord.of(data, table.num_rows).to_dict()
        self.save()
        with atomic_path(path) as tmp:
            tmp.write_bytes(data)

    def read(self, path: Path, schema: pa.Schema | None = None) -> pa.Table:
        verify(path, self.get(path))
        return pq.read_table(path, schema=schema)
