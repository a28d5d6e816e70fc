"""The replay's names that a command line needs without loading the replay (torch, the learners): the default
policies, the budget-free ones, the replay modes, and its error. ``replay.frontier`` re-exports them."""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from sparq_replay.errors import SparqError

DEFAULT_POLICIES = ("no_oracle", "random", "always", "sparq", "uncertainty", "hindsight")
BUDGET_FREE = ("no_oracle",)
DEFAULT_ATTEMPT_DRAWS = 20_000
"""Physics draws of the ``chain`` mode's attempt model (docs/results/chain.md: its accuracy at this size)."""


class FrontierError(SparqError):
    """A frontier cannot be planned or resumed as asked."""


class ReplayMode(StrEnum):
    """The name of the world a cell acts in (:mod:`~sparq_replay.replay.world`): what an unqueried step of a cell
    executes and what its policy's progress statistics see. In the log's world (the first three) a queried step
    executes the oracle's logged branch, and the states, cubes and episode boundaries are the log's:

    * ``logged``: the log's learner branch (the logged learner's proposal and its outcome), the default;
    * ``own``: the cell's own learner's proposal, simulated again from the logged pre-attempt state (schema 2),
      and the policy's progress statistics from those outcomes;
    * ``own-actions``: the own proposals and outcomes for the learner, but the progress statistics of ``logged``
      (so that the two effects can be told apart in ``validate``'s decomposition).

    In the chain modes each cell lives its own episodes on the log's cube sequence: its own proposals, its own
    states (the cube where its own attempts left it), its episode ended by its own success or last attempt, the
    teacher answering its own state (:mod:`~sparq_replay.replay.chain`):

    * ``chain``: each attempt's outcome from the attempt model (:mod:`~sparq_replay.attempts`);
    * ``chain-physics``: each attempt simulated in PyBullet: the chain's reference, which equals the online run of
      the same policy, budget, seed and cubes (as costly as that run; a diagnostic).
    """

    LOGGED = "logged"
    OWN_ACTIONS = "own-actions"
    OWN = "own"
    CHAIN = "chain"
    CHAIN_PHYSICS = "chain-physics"

    @property
    def walks_chain(self) -> bool:
        """Each cell lives its own episodes on the log's cube sequence (not the log's trajectory)."""
        return self in (ReplayMode.CHAIN, ReplayMode.CHAIN_PHYSICS)

    @property
    def diagnostic(self) -> bool:
        """A mode for measuring the replay (``validate``'s decomposition, the chain's physics reference), not for
        mapping a frontier."""
        return self in (ReplayMode.OWN_ACTIONS, ReplayMode.CHAIN_PHYSICS)

    @property
    def needs_state(self) -> bool:
        """The log must hold the pre-attempt state (schema 2) to simulate an attempt again from a logged step."""
        return self in (ReplayMode.OWN, ReplayMode.OWN_ACTIONS)

    def check(self, log: Any) -> None:
        """Raise :class:`~sparq_replay.log.reader.LogError` if ``log`` (a replay log) lacks what this mode needs:
        the one check, and the one message, of every command that replays in this mode."""
        from sparq_replay.log.reader import LogError

        if self.needs_state and not log.has_state:
            raise LogError(f"{log.run.path} is a schema version {log.run.manifest.schema_version} log without the "
                           f"pre-attempt state; `replay` {self.value} needs a log of schema 2: collect it again with "
                           "this version, or replay it logged")
        from sparq_replay.sim.tasks import resolve_task, states_whole

        task = resolve_task(log.config.env.task)
        if self.needs_state and not states_whole(task):
            raise LogError(f"{log.run.path} is a log of task {task.name!r}, whose log does not hold the whole state "
                           f"an attempt starts from; `replay` {self.value} cannot simulate it again: replay it "
                           "logged (`--replay logged`)")
        if self.walks_chain and not task.attempt_model:
            raise LogError(f"{log.run.path} is a log of task {task.name!r}, which has no attempt model yet (the "
                           f"chain's stands in for the cube's physics only); `replay` {self.value} cannot walk it: "
                           "replay it logged (`--replay logged`)")


class FrontierReplay(StrEnum):
    """The replay modes a frontier maps: every :class:`ReplayMode` that is not a diagnostic (tested)."""

    LOGGED = "logged"
    OWN = "own"
    CHAIN = "chain"
