"""The replay's screen: each candidate scored by replay cells of the log (batched, several seeds), beside random
and the policy's own settings (the paper's) at the same budget and seeds.

A cell is the replay frontier's (``replay.cell``) with the candidate's settings in ``CellSpec.query``; the
reference cells (random, the policy's own settings) have none, so their ids are the replay frontier's. Each
finished cell is kept in the study folder's cell store (``replay/cell_store.py``, the frontier's: checksummed,
atomic, verified when read), so a killed study loses at most the walks in flight and a corrupted cell is named
(``sparq-replay check`` finds it too). **A replay score is
an estimate of a replay**, not an online result.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypedDict

from sparq_replay import numerics
from sparq_replay.numerics import numerics_label
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.cell_store import CELLS, CellStore, run_unfinished_cells
from sparq_replay.replay.runner import CellRunner
from sparq_replay.stats.intervals import BASELINE, t_interval
from sparq_replay.tune.plan import RECORD, TuneError, TunePlan

OLD_CELLS = "replay"
"""Where a study of 0.5 or earlier kept its cells."""

#: The settings of the reference that stands for the policy as the log's config (the paper's) sets it.
PAPER: tuple[tuple[str, Any], ...] = ()


def cells_of(plan: TunePlan, policy: str, settings: tuple[tuple[str, Any], ...]) -> list[CellSpec]:
    """A candidate's (or a reference's) replay cells: one per replay seed."""
    return [CellSpec(policy, plan.budget_pct, s, plan.log, eval_episodes=plan.eval_episodes,
                     sparq_tuning=plan.sparq_tuning, query=settings, replay=plan.replay) for s in plan.replay_seed_list()]


def reference_cells(plan: TunePlan) -> list[CellSpec]:
    """Random's cells and the policy's own (paper) settings' cells."""
    return cells_of(plan, BASELINE, ()) + cells_of(plan, plan.policy, PAPER)


def cell_store(folder: Path) -> CellStore:
    """A study's cells: the one cell store (``replay/cell_store.py``) in the study folder. A study folder of
    0.5 or earlier (its cells as single files under ``replay/``) is refused, not silently screened again."""
    folder = Path(folder)
    if any((folder / OLD_CELLS).glob("*.parquet")):
        raise TuneError(f"{folder} is a study of sparq-replay 0.5 or earlier (its cells in {OLD_CELLS}/): continue "
                        "it with that version, or give another `out` (`force` replaces it)")
    return CellStore(folder)


def same_log_cells(source: Path, plan: TunePlan) -> list[str]:
    """The ids of the finished cells of ``source`` this plan's study could read, if ``source`` is a tuning study of
    the same log and numerics (its record names the same log folder and run), else none: a cell's id carries every
    setting that changes its result but the log."""
    record = Path(source) / RECORD
    if not record.is_file() or not (Path(source) / CELLS).is_dir():
        return []
    asked = json.loads(record.read_text())
    if asked.get("log_run_id") != plan.log_run_id or Path(str(asked.get("log"))).resolve() != Path(plan.log).resolve():
        return []
    if asked.get("numerics") != numerics_label(numerics.here()):  # cells this machine would not make
        return []
    # This study's own cells only: the references' (random, the policy's own settings) and its policy's
    # candidates' (the reference's id with the candidate's settings digest after it).
    ids = [spec.cell_id for spec in reference_cells(plan)]
    return [c for c in CellStore(Path(source)).finished_ids() if any(c == i or c.startswith(f"{i}-q") for i in ids)]


def link_finished_cells(source: Path, folder: Path, plan: TunePlan) -> int:
    """Hard-link another study's finished cells of the same log into this study's store, never over a cell there
    (``tune --reuse``): random's and the paper's settings' cells, and any candidate of the same settings, are then
    read, not made again. Returns the cells linked."""
    mine, theirs = cell_store(folder), CellStore(Path(source))
    return sum(mine.link_from(theirs, cell_id) for cell_id in same_log_cells(source, plan))


def run_cells(cache: CellStore, runner: CellRunner, specs: Sequence[CellSpec],
              on_progress: Callable[[int, int], None] | None = None) -> None:
    """Run every unfinished cell of ``specs`` (each once, however often listed), saving each as it finishes."""
    run_unfinished_cells(cache, runner, specs, (lambda d, t, _s: on_progress(d, t)) if on_progress else None)


class ReplayScore(TypedDict):
    """A candidate's replay score (:func:`replay_score`), as its row's columns."""

    replay: float
    replay_low: float
    replay_high: float
    replay_diff: float
    replay_diff_low: float
    replay_diff_high: float
    replay_seeds: int


def replay_score(cache: CellStore, specs: Sequence[CellSpec], plan: TunePlan) -> ReplayScore:
    """A candidate's replay score: mean held-out success over its cells with the t interval over seeds, and its
    paired difference with random's cells of the same seeds (an estimate of a replay)."""
    own = {s.seed: cache.row(s)["success_rate"] for s in specs}
    random = {s.seed: cache.row(s)["success_rate"] for s in cells_of(plan, BASELINE, ())}
    seeds = sorted(own)
    mean, low, high = t_interval([own[s] for s in seeds])
    diff, dlow, dhigh = t_interval([own[s] - random[s] for s in seeds])
    return ReplayScore(replay=mean, replay_low=low, replay_high=high, replay_diff=diff, replay_diff_low=dlow,
                       replay_diff_high=dhigh, replay_seeds=len(seeds))
