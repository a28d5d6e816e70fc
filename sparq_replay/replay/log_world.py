"""The log's world (``logged``, ``own-actions`` and ``own`` replay): every cell sees the log's states in the log's
order; an unqueried step executes the logged learner's action (``logged``) or the cell's own proposal simulated
again from the logged pre-attempt state (the own modes). A queried step executes the teacher's logged branch."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sparq_replay.replay.cell import StepOutcome
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.replay.world import Attempted
from sparq_replay.rows import Row
from sparq_replay.sim.env import as_executed
from sparq_replay.sim.tasks import make_env


class LogWorld:
    """The log's trajectory as every cell's world (:class:`~sparq_replay.replay.world.World`)."""

    def __init__(self, log: ReplayLog, mode: ReplayMode) -> None:
        mode.check(log)
        self.log, self.mode = log, mode
        self.own = mode is not ReplayMode.LOGGED
        """An unqueried step executes the cell's own proposal, simulated again from the logged state."""
        self.env = make_env(log.config.env, log.config.learner.gamma) if self.own else None
        self.episode_over = log.episode_over()

    def observe(self, step: int) -> np.ndarray:
        return self.log.obs[step]

    def shown(self, step: int, drawn: np.ndarray) -> np.ndarray:
        # Every mode draws each member's proposal, as its online learner would have drawn it, so that the members'
        # generators advance as online; ``logged`` then shows (and executes) the log's learner action instead.
        return drawn if self.own else np.tile(self.log.learner.action[step], (len(drawn), 1))

    def where(self, k: int, step: int) -> tuple[int, int]:
        return int(self.log.episode[step]), int(self.log.t[step])

    def answer(self, k: int, step: int) -> np.ndarray | None:
        return None if self.log.abstained[step] else self.log.oracle.action[step]

    def attempt(self, k: int, step: int, action: np.ndarray, teacher: bool) -> Attempted:
        log = self.log
        logged = StepOutcome.of(log.oracle if teacher else log.learner, step)
        outcome = logged
        if self.env is not None and not teacher:
            outcome = StepOutcome.simulated(self.env.attempt_from(log.state(step), as_executed(action)))
        seen = logged if self.mode is ReplayMode.OWN_ACTIONS else outcome
        # The episode ends where the log's does or where the cell's own executed outcome ends it: a cell that queried
        # a step the log's learner failed sees the teacher's success end its episode, as online.
        return Attempted(outcome, seen, bool(self.episode_over[step]) or seen.terminated or seen.truncated)

    def attempt_all(self, step: int, moves: Sequence[tuple[np.ndarray, bool]]) -> list[Attempted]:
        return [self.attempt(k, step, action, teacher) for k, (action, teacher) in enumerate(moves)]

    def queried(self, k: int) -> None:
        pass

    def drawn_against(self, step: int) -> np.ndarray | None:
        return self.log.learner.action[step]

    def row_fields(self, k: int) -> Row:
        return {}

    def __enter__(self) -> LogWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.env is not None:
            self.env.close()
