"""The counterfactual branch of a dense log, simulated in this process or off the critical path.

An attempt's outcome is a function of its pre-attempt state and its action only (every attempt starts from the
env's pristine snapshot with the committed cube pose, contact caches forgotten; ``tests/test_state.py``). So the
branch the learner does not execute can be simulated by another process holding the same world, built from the
same files: :class:`BranchWorker` is one such process, fed (state, action) through a pipe and answering in order,
while this process runs the executed attempt and the SAC update. Its outcomes are bit-identical to
:class:`InlineBranches` (``tests/test_branches.py``). The learner never reads the branch at the step it is taken
(only the log does), so the collector asks for it ``lag`` steps later.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections import deque
from typing import Any, Protocol

import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.sim.env import AttemptOutcome, AttemptState
from sparq_replay.sim.tasks import TaskEnv, make_env


class Branches(Protocol):
    """Branch simulations asked for in order and answered in the same order."""

    #: Steps the caller lets pass before it asks for an answer (0: it is ready at once).
    lag: int

    def submit(self, state: AttemptState, action: np.ndarray) -> None:
        """Ask for ``action`` (as the env executes it) simulated from ``state``."""
        ...

    def next(self) -> AttemptOutcome:
        """The outcome of the oldest unanswered request (waits for it)."""
        ...

    def close(self) -> None:
        ...


class InlineBranches:
    """Branches simulated at once by the collector's own env (the fallback, and a 1-core machine's choice)."""

    lag = 0

    def __init__(self, env: TaskEnv) -> None:
        self.env = env
        self._done: deque[AttemptOutcome] = deque()

    def submit(self, state: AttemptState, action: np.ndarray) -> None:
        self._done.append(self.env.attempt_from(state, action))

    def next(self) -> AttemptOutcome:
        return self._done.popleft()

    def close(self) -> None:
        self._done.clear()


def _serve(conn: Any, config: EnvConfig, gamma: float) -> None:
    """The worker: one env, (state, action) in, outcome out, until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the collector's to handle; it closes the pipe
    import torch

    torch.set_num_threads(1)
    env = make_env(config, gamma)
    try:
        while True:
            try:
                state, action = conn.recv()
            except (EOFError, OSError):
                return
            conn.send(env.attempt_from(state, action))
    finally:
        env.close()


class BranchWorker:
    """Branches simulated by a separate process with the same world (one spawned process, one simulator)."""

    #: Answers are taken this many steps late, so the collector rarely waits on one. Measured
    #: (benchmarks/bench_collect.py, 1,500 steps): 0.717 of plain SB3 at 8, 0.673 at 1; 0.765 at 8 and 3,000 steps
    #: once the worker started before the collector's setup.
    lag = 8

    def __init__(self, config: EnvConfig, gamma: float) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, config, gamma), name="sparq-replay-branches")
        self._proc.start()
        child.close()
        self._waiting = 0
        self._answered: deque[AttemptOutcome] = deque()

    def submit(self, state: AttemptState, action: np.ndarray) -> None:
        while self._conn.poll():  # take the answers waiting, so the worker never blocks on a full pipe
            self._answered.append(self._recv())
        self._conn.send((state, np.asarray(action)))
        self._waiting += 1

    def next(self) -> AttemptOutcome:
        if self._answered:
            return self._answered.popleft()
        if self._waiting == 0:
            raise RuntimeError("no branch was asked for")
        return self._recv()

    def _recv(self) -> AttemptOutcome:
        try:
            out = self._conn.recv()
        except (EOFError, OSError) as err:
            raise RuntimeError(f"the branch worker (pid {self._proc.pid}) died: exit code {self._proc.exitcode}") from err
        self._waiting -= 1
        return out

    def close(self) -> None:
        self._conn.close()  # the worker sees the end of the pipe and exits
        self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
