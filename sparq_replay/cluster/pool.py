"""Where work runs: one small interface over this machine's processes and a Ray cluster.

A :class:`TaskPool` runs independent tasks (a lockstep walk of replay cells, an online run) and hands each
result back to the driver as it finishes, so the driver alone writes results. :class:`LocalPool` runs them in
``jobs`` worker processes with one torch thread each (faster here than two threads in one process), forked from a
fork server that imported torch, SB3 and PyBullet once (:func:`worker_context`);
:class:`~sparq_replay.cluster.ray_pool.RayPool` runs them on a Ray cluster. Large read-only inputs (a log's arrays) go
through :meth:`TaskPool.share`: locally a worker loads them once per process from their path, on Ray they are
put into the object store once.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol, TypeVar

from sparq_replay.errors import InputError

R = TypeVar("R")
#: How often the driver drains progress while it waits for tasks (seconds).
POLL = 0.5


class TaskPool(Protocol):
    """Runs tasks somewhere and reports each result in the driver."""

    #: Tasks that run at once (sizes lockstep walks so that no worker idles at the end).
    slots: int
    #: Whether tasks may run on other machines (so a folder they write must be one every node sees).
    remote: bool
    #: Cores per task, and so torch threads per task.
    cpus_per_task: int

    def map(self, fn: Callable[..., R], tasks: Sequence[tuple[Any, ...]], on_done: Callable[[int, R], None],
            on_idle: Callable[[], None] | None = None) -> None:
        """Run ``fn(*tasks[i])`` for every i; call ``on_done(i, result)`` in this process as each finishes (in any
        order) and ``on_idle()`` every :data:`POLL` seconds while waiting. An error in a task is raised here."""
        ...

    def share(self, path: Path, load: Callable[[Path], Any]) -> Any:
        """A handle to ``load(path)`` that tasks receive as an argument (the loaded value or its path)."""
        ...

    def progress_queue(self) -> Any:
        """A context manager yielding a queue that tasks can ``put`` progress into and the driver reads."""
        ...

    def require_shared(self, folder: Path | str) -> None:
        """Raise unless every machine a task may run on sees ``folder`` by this path."""
        ...


#: What a local worker needs before its first task (a replay cell, an online run): imported once per driver, in
#: the fork server the workers fork from, not once per worker. Measured (benchmarks/bench_pool.py, 2 workers): a
#: fresh pool took 5.7 s to its first results with spawned workers, 0.2 s with forked ones (the server once: 5.3 s).
#: ``torch._dynamo`` too: torch imports it at the first optimizer a process builds (2.7 s of a tiny frontier's 7.6 s
#: in one process, profiled), which every cell and online run does.
PRELOAD = ("sparq_replay.replay.cell", "sparq_replay.online.collect", "torch._dynamo")


def worker_context(start: str = "forkserver") -> Any:
    """The multiprocessing context of local workers: ``forkserver``, preloaded with :data:`PRELOAD`. A spawned
    worker started a fresh interpreter and imported torch, SB3 and PyBullet (about 4 s of CPU here, every pool, every
    worker); a worker forked from the server starts with them imported. The server is one clean process started
    (by ``spawn``'s means) on the first pool and ended with the driver; it never runs a task, so no torch thread
    or simulator exists when it forks. ``start="spawn"`` gives the spawned workers of before (a benchmark's
    baseline; a platform without fork)."""
    ctx = mp.get_context(start)
    if start == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


def end_with_driver() -> None:
    """A worker's initializer: a daemon thread that ends the worker once its driver is gone. A driver killed by
    SIGKILL (a power cut, a fail point, ``kill -9``) closes nothing, and its workers were seen waiting on for 13
    minutes, idle, holding 600 MB each. The thread waits on the pipe multiprocessing keeps from the driver to each
    worker (``parent_process()``'s sentinel), which closes when the driver ends, however it ends. Not the parent
    process: a forked worker's parent is the fork server, which itself waits until every worker it forked (each holds
    its pipe) has ended."""
    driver = mp.parent_process()
    if driver is None:
        return

    def watch() -> None:
        driver.join()
        os._exit(1)

    threading.Thread(target=watch, name="end-with-driver", daemon=True).start()


class LocalPool:
    """Tasks on this machine: in this process when ``jobs`` is 1 (or there is one task), else in ``jobs`` worker
    processes (:func:`worker_context`), kept from one ``map`` to the next (a study's rounds would otherwise start
    fresh workers each time: about 10 s a round measured here with spawned ones) until :meth:`close`."""

    remote = False
    cpus_per_task = 1

    def __init__(self, jobs: int = 1, start: str = "forkserver") -> None:
        if jobs < 1:
            raise InputError(f"`jobs` must be >= 1, got {jobs}")
        if start not in ("forkserver", "spawn"):
            raise InputError(f"start must be 'forkserver' or 'spawn', got {start!r}")
        self.slots = jobs
        self.start = start
        self._executor: ProcessPoolExecutor | None = None

    def map(self, fn: Callable[..., R], tasks: Sequence[tuple[Any, ...]], on_done: Callable[[int, R], None],
            on_idle: Callable[[], None] | None = None) -> None:
        if self.slots == 1 or len(tasks) <= 1:
            for i, args in enumerate(tasks):
                on_done(i, fn(*args))
            return
        if self._executor is None:
            self._executor = ProcessPoolExecutor(max_workers=self.slots, mp_context=worker_context(self.start),
                                                 initializer=end_with_driver)
        try:
            pending = {self._executor.submit(fn, *args): i for i, args in enumerate(tasks)}
            while pending:
                done, _ = wait(pending, timeout=POLL if on_idle else None, return_when=FIRST_COMPLETED)
                if on_idle:
                    on_idle()
                for future in done:
                    on_done(pending.pop(future), future.result())
        except BaseException:
            self.close()  # a failed or interrupted map leaves no workers (and no broken pool) behind
            raise

    def close(self) -> None:
        """Stop the worker processes (a later ``map`` starts new ones)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def share(self, path: Path, load: Callable[[Path], Any]) -> Any:
        return str(path)  # each worker process loads (and caches) it itself: no copy through a pipe

    def require_shared(self, folder: Path | str) -> None:
        return None  # one machine: every task sees the driver's folders

    @contextmanager
    def progress_queue(self) -> Iterator[Any]:
        if self.slots == 1:
            yield queue_mod.Queue()
            return
        with worker_context(self.start).Manager() as manager:
            yield manager.Queue()


def drain(q: Any, handle: Callable[[Any], None]) -> None:
    """Hand every item waiting in a progress queue to ``handle``."""
    while True:
        try:
            item = q.get_nowait()
        except queue_mod.Empty:  # ray.util.queue.Empty is one too
            return
        handle(item)
