"""The query-policy Protocol and the typed, causal context it decides from.

A policy sees one :class:`StepContext` per step, built by :class:`~sparq_replay.querying.gate.QueryGate` from
what has happened so far, never from the future: online in ``collect`` from the live run, offline in replay
from the log. The same policy object, unchanged, runs in both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class ProgressStats:
    """The progress proxy J_t and what SPARQ derives from it (all causal: past executed steps only)."""

    j: float
    """Current progress estimate J_t (NaN until the first window is complete)."""
    delta_j: float
    """Delta J_t: change of J at its latest update (0.0 before two estimates exist)."""
    best_j: float
    """Best J so far (NaN until the first estimate)."""
    steps_since_improvement: int
    """Steps since J last exceeded its best (counts from the run's start until the first estimate)."""
    episodes_done: int
    """Completed episodes so far."""


@dataclass(frozen=True)
class LearnerDiagnostics:
    """The learner's view of its own proposal."""

    q_min: float
    """min(Q1, Q2) of the proposal."""
    q_gap: float
    """|Q1 - Q2| of the proposal: the critics' disagreement."""
    log_prob: float
    """Log-density of the proposal under the current actor (NaN during uniform warm-up)."""
    ent_coef: float
    """SAC's entropy coefficient alpha."""


@dataclass(frozen=True)
class StepContext:
    """Everything a query policy may know at step ``step``, before the step is taken."""

    step: int
    """Global step index, 0-based."""
    episode: int
    """Episode index, 0-based."""
    t: int
    """Attempt index within the episode, 0-based."""
    total_steps: int
    """Steps the run (or replay) will take in all."""
    budget_total: int
    """The hard budget B (queries)."""
    budget_remaining: int
    """Queries left; when 0 no query is made, whatever the policy says."""
    queries_used: int
    """Queries made so far."""
    obs: tuple[float, float]
    """The observation (normalised cube x, y)."""
    proposal: tuple[float, float]
    """The learner's proposed action."""
    diagnostics: LearnerDiagnostics
    """The learner's critics and actor on that proposal."""
    progress: ProgressStats
    """The progress proxy."""


@dataclass(frozen=True)
class Decision:
    """A policy's answer for one step."""

    query: bool
    """Ask the oracle."""
    reason: str = ""
    """Why (e.g. 'worsening', 'stagnation', 'random', 'cooldown'); logged for the explainer."""
    cooldown: int = 0
    """The policy's cooldown counter after this decision (0 for policies without one)."""


@runtime_checkable
class QueryPolicy(Protocol):
    """A query policy: decides from a :class:`StepContext` whether to ask the oracle.

    A user's own policy is any class with these two methods whose constructor takes a
    :class:`~sparq_replay.config.QueryConfig`; load it with ``--policy module:Class``.
    """

    def reset(self, rng: np.random.Generator) -> None:
        """Start a fresh run; ``rng`` is the policy's only source of randomness."""
        ...

    def decide(self, ctx: StepContext) -> Decision:
        """Decide for one step. Called exactly once per step, in step order."""
        ...


@runtime_checkable
class NeedsLog(Protocol):
    """A non-causal policy (``causal = False``): before the walk it is handed the whole log's per-step gain
    (oracle-branch minus learner-branch reward, NaN where the teacher abstained) and the budget. Replay only."""

    def prepare(self, gain: np.ndarray, budget_queries: int) -> None:
        """Called once, before the walk (and before ``reset``)."""
        ...
