"""Running cells: one small interface, so a distributed engine can be plugged in without touching replay.

:class:`LocalRunner` runs cells in this process (``jobs = 1``) or in a pool of worker processes, one torch
thread each (faster here than two threads in one process).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Protocol

from sparq_replay.replay.cell import CellResult, CellSpec, run_cell


class CellRunner(Protocol):
    """Runs cells and reports each as it finishes (in any order)."""

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        """Run every cell; call ``on_done`` in this process once per finished cell."""
        ...


def _run(spec: CellSpec) -> CellResult:
    return run_cell(spec)[0]


class LocalRunner:
    """Cells on this machine, ``jobs`` at a time."""

    def __init__(self, jobs: int = 1) -> None:
        self.jobs = max(1, jobs)

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        if self.jobs == 1 or len(cells) <= 1:
            for spec in cells:
                on_done(spec, _run(spec))
            return
        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=mp.get_context("spawn")) as pool:
            pending = {pool.submit(_run, spec): spec for spec in cells}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    spec = pending.pop(future)
                    on_done(spec, future.result())
