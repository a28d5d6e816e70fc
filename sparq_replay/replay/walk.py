"""Walking cells: the one entry point, whatever the replay mode. Cells that share a log and a mode walk in
lockstep, one learner member per cell: along the log's own trajectory (:mod:`~sparq_replay.replay.logwalk`:
``logged``, ``own-actions``, ``own``) or each on its own chain of episodes (:mod:`~sparq_replay.replay.chain`:
``chain``, ``chain-physics``)."""

from __future__ import annotations

from collections.abc import Sequence

from sparq_replay.learners.base import DEFAULT_LEARNER, Learner
from sparq_replay.replay.cell import CellResult, CellSpec, walk_mode_of
from sparq_replay.replay.chain import walk_chain
from sparq_replay.replay.logwalk import walk_logged
from sparq_replay.replay.stream import ReplayLog


def walk_cells(specs: Sequence[CellSpec], log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER,
               threads: int = 1) -> tuple[list[CellResult], Learner]:
    """Replay, retrain and evaluate cells of one log and one mode in lockstep; their results and the learner.
    A cell's result does not depend on which other cells share its walk. ``threads``: torch threads."""
    walk = walk_chain if walk_mode_of(specs).walks_chain else walk_logged
    return walk(specs, log, learner, threads)


def run_cell(spec: CellSpec, log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER) -> tuple[CellResult, Learner]:
    """Replay, retrain and evaluate one cell; returns its result and the trained learner (one member)."""
    results, model = walk_cells([spec], log, learner)
    return results[0], model
