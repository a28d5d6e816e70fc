"""What a replay cell acts in: a :class:`World`, one method per question the walk (:mod:`~sparq_replay.replay.walk`)
asks of it at a step — what the cells observe, which proposals their gates see, where each cell stands in its
episode, what the teacher answers, what an executed action does and whether it ends the episode.

Each :class:`~sparq_replay.replay.terms.ReplayMode` names one world:

* the log's world (:mod:`~sparq_replay.replay.log_world`): ``logged``, ``own-actions`` and ``own``, every cell at
  the log's states in the log's order;
* the chain's world (:mod:`~sparq_replay.replay.chain`): ``chain`` (attempts from the attempt model) and
  ``chain-physics`` (attempts in PyBullet), every cell on its own episodes on the log's cube sequence.

Every world computes an attempt's reward and truncation through :func:`~sparq_replay.sim.task.attempt_reward`, the
function the env calls, so that a world in physics is the online run by construction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sparq_replay.replay.cell import StepOutcome
from sparq_replay.rows import Row


@dataclass(frozen=True)
class Attempted:
    """What one cell's executed action did: the outcome it stores and trains on, the outcome its policy's progress
    statistics see (the log's in ``own-actions``), and whether that ends the cell's episode."""

    outcome: StepOutcome
    seen: StepOutcome
    ended: bool


class World(Protocol):
    """The world of one lockstep walk's cells (cell ``k`` is the walk's ``k``-th member). A context manager that
    closes what it opened."""

    def observe(self, step: int) -> np.ndarray:
        """The observation at ``step``: one for every cell ([obs]) or one row per cell ([K, obs])."""
        ...

    def shown(self, step: int, drawn: np.ndarray) -> np.ndarray:
        """[K, action]: the proposals the cells' gates see and execute unqueried, given their learners' own draws."""
        ...

    def where(self, k: int, step: int) -> tuple[int, int]:
        """Cell ``k``'s (episode, attempt) at ``step``, for its gate's context."""
        ...

    def answer(self, k: int, step: int) -> np.ndarray | None:
        """The teacher's answer at cell ``k``'s state (None: it abstains)."""
        ...

    def attempt(self, k: int, step: int, action: np.ndarray, teacher: bool) -> Attempted:
        """Cell ``k`` executes ``action`` (the teacher's answer if ``teacher``, else its shown proposal)."""
        ...

    def attempt_all(self, step: int, moves: Sequence[tuple[np.ndarray, bool]]) -> list[Attempted]:
        """Every cell's :meth:`attempt` at ``step`` (``moves[k]``: its action and whether the teacher's), in one
        call: each cell's outcome is the one :meth:`attempt` gives it alone, bit for bit."""
        ...

    def queried(self, k: int) -> None:
        """Cell ``k`` asked the teacher at this step."""
        ...

    def drawn_against(self, step: int) -> np.ndarray | None:
        """The action a cell's own draw is measured against for its action gap (the log's learner's), or None."""
        ...

    def row_fields(self, k: int) -> Row:
        """What cell ``k``'s frontier row adds from its world (the chain's trust figure, its labels' sources)."""
        ...

    def __enter__(self) -> World: ...

    def __exit__(self, *exc: object) -> None: ...
