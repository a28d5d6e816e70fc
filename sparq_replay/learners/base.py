"""The one seam between the replay and its learner: K members fed, trained, asked and evaluated together.

The replay (``replay/cell.py``) calls a learner only through :class:`Learner`. Two implement it: the SB3
reference (:class:`~sparq_replay.learners.sb3.SB3Learner`, one stable-baselines3 SAC per member) and the batched
SAC (:class:`~sparq_replay.learners.batched.BatchedSAC`, all members in stacked tensors), which equals it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Protocol

import gymnasium as gym
import numpy as np

from sparq_replay.config import LearnerConfig
from sparq_replay.errors import InputError
from sparq_replay.querying.base import LearnerDiagnostics


class LearnerKind(StrEnum):
    """The learner a replay cell trains: the batched SAC (bit-equal to SB3's) or SB3's own."""

    BATCHED = "batched"
    SB3 = "sb3"


LEARNERS = tuple(k.value for k in LearnerKind)
#: What every entry point trains with unless told otherwise (bit-equal to the reference, ``tests/test_batched.py``).
DEFAULT_LEARNER = "batched"

#: Diagnostics handed to policies that say they never read them (``reads_diagnostics = False``).
UNREAD = LearnerDiagnostics(float("nan"), float("nan"), float("nan"), float("nan"))


class Learner(Protocol):
    """K independent SAC learners, member k seeded by ``seeds[k]``."""

    k: int

    def add(self, members: np.ndarray, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray,
            reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """Store one transition in each listed member's replay buffer (array rows follow ``members``)."""
        ...

    def train(self, gradient_steps: int, batch_size: int) -> None:
        """``gradient_steps`` SAC updates of every member."""
        ...

    def diagnostics(self, obs: np.ndarray, action: np.ndarray) -> list[LearnerDiagnostics]:
        """Every member's critics and actor at ``obs`` and ``action`` (each one for all, or one row per
        member): min Q, |Q1 - Q2|, log-prob, alpha."""
        ...

    def propose(self, obs: np.ndarray, step: int) -> np.ndarray:
        """Every member's own proposal at ``obs`` as SB3's ``_sample_action`` makes it at step ``step``: a
        uniform draw from its seeded action space before ``learning_starts``, then a sample of its actor, in
        the stored [-1, 1] scale; [K, act]. Draws from each member's generators in SB3's order."""
        ...

    def actor(self, member: int) -> Callable[[np.ndarray], np.ndarray]:
        """Member ``member``'s deterministic policy (observation -> action), detached from later training."""
        ...


def make_learner(kind: str, config: LearnerConfig, env: gym.Env, seeds: Sequence[int], capacity: int) -> Learner:
    """A learner of ``kind`` ('batched' or 'sb3') for ``seeds`` on ``env``'s spaces; ``capacity`` bounds the
    transitions any member will be given."""
    if kind == "batched":
        from sparq_replay.learners.batched import BatchedSAC

        return BatchedSAC(config, env.observation_space, env.action_space, seeds, capacity)  # type: ignore[arg-type]
    if kind == "sb3":
        from sparq_replay.learners.sb3 import SB3Learner

        return SB3Learner(config, env, seeds)
    raise InputError(f"unknown `learner` {kind!r} (known: {', '.join(LEARNERS)})")
