"""The one store of finished replay cells, for every command that makes them (``frontier``, ``validate``, ``tune``,
``explain``).

A cell is addressed by its id, which names every setting that changes its result (``CellSpec.cell_id``), so a
store holds cells of many plans side by side and a plan finds its own by id. Each cell is three small Parquet
files under ``<folder>/cells/`` — its queries, its curve, then its frontier row, whose presence marks the cell
finished — each written atomically through the folder's checksummed records (``log/integrity.py``) and verified
when read, so a killed command loses at most the cells in flight and a corrupted cell is named, here and by
``sparq-replay check``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import pyarrow as pa

from sparq_replay import faults
from sparq_replay.errors import SparqError
from sparq_replay.log.integrity import FolderRecords, IntegrityError
from sparq_replay.replay.cell import CellResult, CellSpec
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.schema import CURVES, FRONTIER, QUERIES, RESULT_TABLES
from sparq_replay.rows import Row

CELLS = "cells"
"""The store's sub-folder of its folder."""


class CellStoreError(SparqError):
    """A stored cell is unreadable (its checksum does not match); the message says which and what to do."""


class CellStore:
    """Finished cells under ``folder/cells``, recorded in ``folder``'s checksums."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        (self.folder / CELLS).mkdir(parents=True, exist_ok=True)
        self.records = FolderRecords(self.folder)

    def path(self, spec: CellSpec, table: str) -> Path:
        return self.path_of(spec.cell_id, table)

    def path_of(self, cell_id: str, table: str) -> Path:
        return self.folder / CELLS / f"{cell_id}.{table}.parquet"

    def finished_ids(self) -> list[str]:
        """The ids of every finished cell here, sorted."""
        return sorted(p.name.removesuffix(".frontier.parquet") for p in (self.folder / CELLS).glob("*.frontier.parquet"))

    def finished(self, spec: CellSpec) -> bool:
        return self.path(spec, "frontier").exists()

    def save(self, spec: CellSpec, result: CellResult) -> None:
        """Write a cell atomically, its frontier row last (its presence marks the cell finished)."""
        key = {"policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed}
        reasons = result.reasons or [""] * len(result.queries)
        queries = [{**key, "step": s, "reason": r} for s, r in zip(result.queries, reasons, strict=True)]
        self.records.write(self.path(spec, "queries"), pa.Table.from_pylist(queries, schema=QUERIES))
        self.records.write(self.path(spec, "curves"), pa.Table.from_pylist(result.curve, schema=CURVES))
        faults.point("cell")
        self.records.write(self.path(spec, "frontier"), pa.Table.from_pylist([result.row], schema=FRONTIER))

    def read(self, spec: CellSpec, table: str) -> pa.Table:
        """One table of a finished cell, verified against its checksum."""
        path = self.path(spec, table)
        try:
            return self.records.read(path, schema=RESULT_TABLES[table])
        except IntegrityError as err:
            raise CellStoreError(f"{err}; delete {path.with_name(spec.cell_id)}.*.parquet to have the cell made "
                                 "again") from err

    def row(self, spec: CellSpec) -> Row:
        """A finished cell's frontier row."""
        return self.read(spec, "frontier").to_pylist()[0]

    def load(self, specs: Sequence[CellSpec], table: str) -> pa.Table:
        """One table of every finished cell of ``specs``, in their order."""
        parts = [self.read(spec, table) for spec in specs if self.finished(spec)]
        return pa.concat_tables(parts) if parts else RESULT_TABLES[table].empty_table()

    def link_from(self, other: CellStore, cell_id: str) -> bool:
        """Hard-link another store's finished cell into this one, its checksums with it (never over a cell here);
        returns whether it was linked."""
        if self.path_of(cell_id, "frontier").exists() or not other.path_of(cell_id, "frontier").exists():
            return False
        for table in ("queries", "curves", "frontier"):  # the frontier row last: then the cell is finished
            source, target = other.path_of(cell_id, table), self.path_of(cell_id, table)
            record = other.records.get(source)
            if record is not None:
                self.records.records[self.records.key(target)] = record
            os.link(source, target)
        self.records.save()
        return True


def run_unfinished_cells(store: CellStore, runner: CellRunner, specs: Sequence[CellSpec],
                         on_progress: Callable[[int, int, CellSpec | None], None] | None = None) -> None:
    """Run every unfinished cell of ``specs`` (each once, however often listed), saving each as it finishes."""
    unique = list(dict.fromkeys(specs))
    todo = [s for s in unique if not store.finished(s)]
    done = len(unique) - len(todo)
    if on_progress:
        on_progress(done, len(unique), None)

    def finished(spec: CellSpec, result: CellResult) -> None:
        nonlocal done
        store.save(spec, result)
        done += 1
        if on_progress:
            on_progress(done, len(unique), spec)

    if todo:
        runner.run(todo, finished)
