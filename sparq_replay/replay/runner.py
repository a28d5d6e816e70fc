"""Running cells: one small interface, so the executor can change without touching replay.

:class:`PoolRunner` runs cells on a :class:`~sparq_replay.cluster.pool.TaskPool`: this machine's processes
(:class:`LocalRunner`) or a Ray cluster (:class:`~sparq_replay.cluster.ray_pool.RayPool`). With the batched learner, cells
that share a log walk it in lockstep in chunks of up to ``chunk`` members (one task per chunk, one torch thread per
core); with the SB3 learner, each cell is its own walk. Results come back to the caller's process, which writes them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from sparq_replay.attempts.draws import physics_draws
from sparq_replay.cluster.pool import LocalPool, TaskPool
from sparq_replay.errors import InputError
from sparq_replay.learners.base import DEFAULT_LEARNER, LEARNERS
from sparq_replay.replay.cell import CellResult, CellSpec, cached_log
from sparq_replay.replay.stream import ReplayLog, load_replay_log
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.replay.walk import walk_cells

#: Members per lockstep walk: past about 16 the batched update costs the same per member (benchmarks/
#: bench_frontier.py), and smaller chunks lose less work to an interruption.
DEFAULT_CHUNK = 32


class CellRunner(Protocol):
    """Runs cells and reports each as it finishes (in any order)."""

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        """Run every cell; call ``on_done`` in this process once per finished cell."""
        ...


def _walk(specs: Sequence[CellSpec], learner: str, log: ReplayLog | str, threads: int) -> list[CellResult]:
    """One lockstep walk (a task): ``log`` is the loaded log (from Ray's object store) or its path."""
    return walk_cells(specs, log if isinstance(log, ReplayLog) else None, learner=learner, threads=threads)[0]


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


class PoolRunner:
    """Cells on a task pool, one lockstep walk per task, as many walks at once as the pool has slots."""

    def __init__(self, pool: TaskPool, learner: str = DEFAULT_LEARNER, chunk: int = DEFAULT_CHUNK) -> None:
        if learner not in LEARNERS:
            raise InputError(f"unknown `learner` {learner!r} (known: {', '.join(LEARNERS)})")
        if chunk < 1:
            raise InputError(f"chunk must be >= 1, got {chunk}")
        self.pool, self.learner, self.chunk = pool, learner, chunk

    def run(self, cells: Sequence[CellSpec], on_done: Callable[[CellSpec, CellResult], None]) -> None:
        # The chain cells' attempt model: its physics draws made once, on the pool, before any walk needs them
        # (each walk would otherwise simulate them on its one core); a cached set is read, not made.
        for path, draws in sorted({(c.log, c.attempt_draws) for c in cells if c.replay is ReplayMode.CHAIN}):
            physics_draws(cached_log(path).config.env, draws, pool=self.pool)
        chunks = plan_chunks(cells, self.learner, self.pool.slots, self.chunk)
        logs: dict[str, Any] = {}
        for log in dict.fromkeys(specs[0].log for specs in chunks):  # each log once: object store on Ray, path here
            logs[log] = self.pool.share(log, load_replay_log)

        def done(i: int, results: list[CellResult]) -> None:
            for spec, result in zip(chunks[i], results, strict=True):
                on_done(spec, result)

        threads = self.pool.cpus_per_task
        self.pool.map(_walk, [(specs, self.learner, logs[specs[0].log], threads) for specs in chunks], done)


class LocalRunner(PoolRunner):
    """Cells on this machine, ``jobs`` walks at a time."""

    def __init__(self, jobs: int = 1, learner: str = DEFAULT_LEARNER, chunk: int = DEFAULT_CHUNK) -> None:
        super().__init__(LocalPool(max(1, jobs)), learner, chunk)

