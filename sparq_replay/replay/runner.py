"""Running cells: one small interface, so a distributed engine can be plugged in without touching replay.

:class:`LocalRunner` runs cells on this machine. With the batched learner, cells that share a log walk it in
lockstep in chunks of up to ``chunk`` members (one process per chunk, ``jobs`` at a time, one torch thread each:
faster here than two threads in one process); with the SB3 learner, each cell is its own walk.
"""

from __future__ import annotations

import math
import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Protocol

from sparq_replay.learners.base import LEARNERS
from sparq_replay.replay.cell import CellResult, CellSpec, run_cells

#: Members per lockstep walk: past about 16 the batched update costs the same per member (benchmarks/
#: bench_frontier.py), and smaller chunks lose less work to an interruption.
DEFAULT_CHUNK = 32


class CellRunner(Protocol):
    """Runs cells and reports each as it finishes (in any order)."""

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        """Run every cell; call ``on_done`` in this process once per finished cell."""
        ...


def _run(specs: Sequence[CellSpec], learner: str) -> list[CellResult]:
    return run_cells(specs, learner=learner)[0]


def plan_chunks(cells: Sequence[CellSpec], learner: str, jobs: int, chunk: int) -> list[list[CellSpec]]:
    """Group cells into lockstep walks: one per cell for 'sb3'; for 'batched', cells of one log in a multiple of
    ``jobs`` balanced chunks of at most ``chunk`` (so no core idles at the end while one chunk runs alone)."""
    if learner == "sb3":
        return [[c] for c in cells]
    by_log: dict[tuple[str, str], list[CellSpec]] = {}  # a walk shares its log and its replay mode
    for c in cells:
        by_log.setdefault((c.log, c.replay), []).append(c)
    out = []
    for group in by_log.values():
        n_chunks = min(jobs * math.ceil(len(group) / (jobs * chunk)), len(group))
        base, extra = divmod(len(group), n_chunks)  # sizes differ by at most one
        start = 0
        for i in range(n_chunks):
            size = base + (1 if i < extra else 0)
            out.append(group[start:start + size])
            start += size
    return out


class LocalRunner:
    """Cells on this machine, ``jobs`` walks at a time."""

    def __init__(self, jobs: int = 1, learner: str = "batched", chunk: int = DEFAULT_CHUNK) -> None:
        if learner not in LEARNERS:
            raise ValueError(f"unknown learner {learner!r} (known: {', '.join(LEARNERS)})")
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1, got {chunk}")
        self.jobs, self.learner, self.chunk = max(1, jobs), learner, chunk

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        chunks = plan_chunks(cells, self.learner, self.jobs, self.chunk)
        if self.jobs == 1 or len(chunks) <= 1:
            for specs in chunks:
                for spec, result in zip(specs, _run(specs, self.learner), strict=True):
                    on_done(spec, result)
            return
        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=mp.get_context("spawn")) as pool:
            pending = {pool.submit(_run, specs, self.learner): specs for specs in chunks}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    specs = pending.pop(future)
                    for spec, result in zip(specs, future.result(), strict=True):
                        on_done(spec, result)
