"""The replay's screen: each candidate scored by replay cells of the log (batched, several seeds), beside random
and the policy's own settings (the paper's) at the same budget and seeds.

A cell is the replay frontier's (``replay.cell``) with the candidate's settings in ``CellSpec.query``; the
reference cells (random, the policy's own settings) have none, so their ids are the replay frontier's. Each
finished cell is one small Parquet file under ``replay/``, written through the study folder's checksummed records
(``log/integrity.py``, atomically, as a frontier's cells are) and verified when read, so a killed study loses at
most the walks in flight and a corrupted cell is named (``sparq-replay check`` finds it too). **A replay score is
an estimate of a replay**, not an online result.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa

from sparq_replay import numerics
from sparq_replay.log.integrity import FolderRecords, IntegrityError
from sparq_replay.numerics import numerics_label
from sparq_replay.replay.cell import CellResult, CellSpec
from sparq_replay.replay.runner import CellRunner
from sparq_replay.stats.intervals import BASELINE, t_interval
from sparq_replay.tune.plan import RECORD, TuneError, TunePlan

#: The settings of the reference that stands for the policy as the log's config (the paper's) sets it.
PAPER: tuple[tuple[str, Any], ...] = ()


def cells_of(plan: TunePlan, policy: str, settings: tuple[tuple[str, Any], ...]) -> list[CellSpec]:
    """A candidate's (or a reference's) replay cells: one per replay seed."""
    return [CellSpec(policy, plan.budget_pct, s, plan.log, eval_episodes=plan.eval_episodes,
                     sparq_tuning=plan.sparq_tuning, query=settings, replay=plan.replay) for s in plan.replay_seed_list()]


def reference_cells(plan: TunePlan) -> list[CellSpec]:
    """Random's cells and the policy's own (paper) settings' cells."""
    return cells_of(plan, BASELINE, ()) + cells_of(plan, plan.policy, PAPER)


class CellCache:
    """Finished replay cells of a study, one Parquet file a cell under ``folder/replay``, each recorded (bytes,
    checksum) in the study folder's ``checksums.json``."""

    def __init__(self, folder: Path) -> None:
        self.root = Path(folder)
        self.folder = self.root / "replay"
        self.folder.mkdir(parents=True, exist_ok=True)

    def _path(self, spec: CellSpec) -> Path:
        return self.folder / f"{spec.cell_id}.parquet"

    def finished(self, spec: CellSpec) -> bool:
        return self._path(spec).exists()

    def save(self, spec: CellSpec, result: CellResult) -> None:
        FolderRecords(self.root).write(self._path(spec), pa.Table.from_pylist([{**result.row, "cell_id": spec.cell_id}]))

    def row(self, spec: CellSpec) -> dict[str, Any]:
        path = self._path(spec)
        try:
            return FolderRecords(self.root).read(path).to_pylist()[0]
        except IntegrityError as err:
            raise TuneError(f"{err}; delete {path} to have the cell made again") from err


def same_log_cells(source: Path, plan: TunePlan) -> list[Path]:
    """The finished replay cells of ``source`` this plan's study could read, if ``source`` is a tuning study of
    the same log and numerics (its record names the same log folder and run), else none: a cell's id carries every setting
    that changes its result but the log."""
    record = Path(source) / RECORD
    if not record.is_file() or not (Path(source) / "replay").is_dir():
        return []
    asked = json.loads(record.read_text())
    if asked.get("log_run_id") != plan.log_run_id or Path(str(asked.get("log"))).resolve() != Path(plan.log).resolve():
        return []
    if asked.get("numerics") != numerics_label(numerics.here()):  # cells this machine would not make
        return []
    # This study's own cells only: the references' (random, the policy's own settings) and its policy's
    # candidates' (the reference's id with the candidate's settings digest after it).
    ids = [spec.cell_id for spec in reference_cells(plan)]
    return sorted(p for p in (Path(source) / "replay").glob("*.parquet")
                  if any(p.stem == i or p.stem.startswith(f"{i}-q") for i in ids))


def link_finished_cells(source: Path, folder: Path, plan: TunePlan) -> int:
    """Hard-link another study's finished cells of the same log into this study's ``replay/`` (never over a
    cell there; ``tune --reuse``): random's and the paper's settings' cells, and any candidate of the same
    settings, are then read, not made again. Returns the cells linked."""
    cache = CellCache(folder)
    theirs, mine = FolderRecords(Path(source)), FolderRecords(cache.root)
    linked = 0
    for cell in same_log_cells(source, plan):
        if not (cache.folder / cell.name).exists():
            record = theirs.get(cell)
            if record is not None:  # its record comes with it (a study made before records has none)
                mine.records[mine.key(cache.folder / cell.name)] = record
                mine.save()
            os.link(cell, cache.folder / cell.name)
            linked += 1
    return linked


def run_cells(cache: CellCache, runner: CellRunner, specs: Sequence[CellSpec],
              on_progress: Callable[[int, int], None] | None = None) -> None:
    """Run every unfinished cell of ``specs`` (each once, however often listed), saving each as it finishes."""
    unique = list(dict.fromkeys(specs))
    todo = [s for s in unique if not cache.finished(s)]
    done = len(unique) - len(todo)
    if on_progress:
        on_progress(done, len(unique))

    def finished(spec: CellSpec, result: CellResult) -> None:
        nonlocal done
        cache.save(spec, result)
        done += 1
        if on_progress:
            on_progress(done, len(unique))

    if todo:
        runner.run(todo, finished)


def replay_score(cache: CellCache, specs: Sequence[CellSpec], plan: TunePlan) -> dict[str, Any]:
    """A candidate's replay score: mean held-out success over its cells with the t interval over seeds, and its
    paired difference with random's cells of the same seeds (an estimate of a replay)."""
    own = {s.seed: cache.row(s)["success_rate"] for s in specs}
    random = {s.seed: cache.row(s)["success_rate"] for s in cells_of(plan, BASELINE, ())}
    seeds = sorted(own)
    mean, low, high = t_interval([own[s] for s in seeds])
    diff, dlow, dhigh = t_interval([own[s] - random[s] for s in seeds])
    return {"replay": mean, "replay_low": low, "replay_high": high, "replay_diff": diff, "replay_diff_low": dlow,
            "replay_diff_high": dhigh, "replay_seeds": len(seeds)}
