"""A person's answers, as data that is never lost: ``<run>/human/answers``, one checksummed Parquet chunk per answer.

Every answer (a click, an abstention, or an undo of the last answer) is one row, appended at once as its own chunk
``answers/chunk-<seq>.parquet``, written atomically after its record is saved in ``human/checksums.json`` (the
results folders' records, ``log/integrity.FolderRecords``): the server acknowledges an answer only when both are
on disk, so a server killed at any point loses no acknowledged answer. A record whose file never landed is an
answer that was not acknowledged; opening the table drops it. Nothing is ever rewritten: an undo is a row of its
own, and :meth:`AnswerTable.effective` reads the rows in order (the last answer of a step counts; an undo
withdraws the step it names). ``human/session.json`` holds the steps the session asks, fixed at its start.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from sparq_replay.errors import SparqError
from sparq_replay.log.atomic import write_json
from sparq_replay.log.check import ANSWERS, HUMAN
from sparq_replay.log.integrity import CHECKSUMS, FolderRecords
from sparq_replay.rows import JsonObject, Row

SESSION = "session.json"

SCHEMA = pa.schema([
    pa.field("seq", pa.int64()), pa.field("step", pa.int64()), pa.field("kind", pa.string()),
    pa.field("abstained", pa.bool_()),
    pa.field("ax", pa.float64()), pa.field("ay", pa.float64()),
    pa.field("x_m", pa.float64()), pa.field("y_m", pa.float64()),
    pa.field("col", pa.float64()), pa.field("row", pa.float64()),
    pa.field("who", pa.string()), pa.field("seconds", pa.float64()), pa.field("time", pa.string()),
])
"""seq: the row's order; kind: 'answer' (a click), 'abstain' ("I cannot tell"), 'undo' (withdraws ``step``);
ax, ay: the answer in the log's normalised action units; x_m, y_m: in metres on the table; col, row: the click
in the picture's pixels; seconds: from the picture shown to the answer; time: UTC, ISO 8601."""

KINDS = ("answer", "abstain", "undo")


class AnswerError(SparqError):
    """A request the table refuses; the message says why in one line."""


@dataclass(frozen=True)
class Answer:
    """A step's answer as it counts: an action (normalised and in metres), or an abstention."""

    step: int
    seq: int
    """Its place in the session's order of answers."""
    abstained: bool
    ax: float
    ay: float
    x_m: float
    y_m: float
    who: str
    seconds: float


class AnswerTable:
    """The answers of one run (the caller holds the run's lock while it writes)."""

    def __init__(self, run_dir: Path) -> None:
        self.folder = Path(run_dir) / HUMAN
        self.chunks = self.folder / ANSWERS
        self.chunks.mkdir(parents=True, exist_ok=True)
        self.records = FolderRecords(self.folder)
        self._repair()
        self.rows: list[dict[str, Any]] = self._read()

    def _repair(self) -> None:
        """Drop the records of chunks that never landed (answers never acknowledged)."""
        gone = [k for k in self.records.records if not (self.folder / k).exists()]
        for k in gone:
            del self.records.records[k]
        if gone:
            self.records.save()

    def _read(self) -> list[dict[str, Any]]:
        return _rows(self.folder, self.records)

    def append(self, row: dict[str, Any]) -> Row:
        """Write one row (``seq`` is given here) as its own chunk, record first; returns the row written."""
        if row.get("kind") not in KINDS:
            raise AnswerError(f"unknown answer kind {row.get('kind')!r}")
        full = {**{f.name: None for f in SCHEMA}, **row, "seq": (self.rows[-1]["seq"] + 1) if self.rows else 0}
        table = pa.Table.from_pylist([full], schema=SCHEMA)
        self.records.write(self.chunks / f"chunk-{full['seq']:08d}.parquet", table)
        self.rows.append(full)
        return full

    def effective(self) -> dict[int, Answer]:
        """step -> the answer that counts."""
        return _effective(self.rows)

    def last_answered(self) -> int | None:
        """The step of the latest answer that still counts (what an undo withdraws), or None."""
        live = self.effective()
        return max(live, key=lambda step: live[step].seq) if live else None


def _effective(rows: list[dict[str, Any]]) -> dict[int, Answer]:
    """step -> the answer that counts, the rows read in order (an undo withdraws its step)."""
    out: dict[int, Answer] = {}
    for r in rows:
        if r["kind"] == "undo":
            out.pop(r["step"], None)
        else:
            out[r["step"]] = Answer(r["step"], r["seq"], r["kind"] == "abstain", r["ax"], r["ay"], r["x_m"], r["y_m"],
                                    r["who"] or "", r["seconds"] if r["seconds"] is not None else math.nan)
    return out


def read_answers(run_dir: Path) -> dict[int, Answer]:
    """The answers that count in a run (none if it has no answer table); checksums verified."""
    if not (Path(run_dir) / HUMAN / CHECKSUMS).exists():
        return {}
    folder = Path(run_dir) / HUMAN
    return _effective(_rows(folder, FolderRecords(folder)))


def _rows(folder: Path, records: FolderRecords) -> list[dict[str, Any]]:
    """Every recorded chunk's row, checksums verified, in the session's order (a chunk without a record was
    never committed by a writer: ``check`` names it, and it is not read)."""
    rows = []
    for path in sorted((folder / ANSWERS).glob("chunk-*.parquet")):
        if records.get(path) is not None:
            rows += records.read(path, schema=SCHEMA).to_pylist()
    return sorted(rows, key=lambda r: r["seq"])


def answers_digest(run_dir: Path) -> str:
    """One digest of every answer chunk's recorded digest, in order: names the answer table a relabelled log
    was made from."""
    import hashlib

    records = json.loads((Path(run_dir) / HUMAN / CHECKSUMS).read_text())
    joined = "".join(f"{k}:{records[k]['blake2b']};" for k in sorted(records) if k.startswith(f"{ANSWERS}/"))
    return hashlib.blake2b(joined.encode(), digest_size=16).hexdigest()


def save_session(run_dir: Path, session: dict[str, Any]) -> JsonObject:
    """Fix the session's asked steps at its start; a later session must ask the same (else :class:`AnswerError`)."""
    path = Path(run_dir) / HUMAN / SESSION
    if path.exists():
        old = json.loads(path.read_text())
        if {k: old.get(k) for k in ("every", "sample", "seed")} != {k: session.get(k) for k in
                                                                    ("every", "sample", "seed")}:
            raise AnswerError(f"{path} asks other steps (every {old.get('every')}, sample {old.get('sample')}, seed "
                              f"{old.get('seed')}); reopen with those settings, or label a copy of the log")
        return old
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, session)
    return session
