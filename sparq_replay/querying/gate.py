"""The query gate: builds each step's causal context, asks the policy, and enforces the hard budget.

Collect and replay both drive a :class:`QueryGate` with the same calls in the same order
(``context`` -> ``decide`` -> ``observe``), which is what makes a replayed policy the online one.
"""

from __future__ import annotations

import math

import numpy as np

from sparq_replay.config import QueryConfig
from sparq_replay.querying.base import Decision, LearnerDiagnostics, QueryPolicy, StepContext
from sparq_replay.querying.progress import ProgressTracker

#: Spawn key of the gate's random stream, beside the run's seed: SeedSequence([seed, GATE_STREAM]).
GATE_STREAM = 11


def oracle_executes(decision: Decision, answered: bool) -> bool:
    """Which branch a step executes, online and in replay alike: the oracle's answer iff the gate queried and
    the teacher answered (an abstention still spends the query; the learner's proposal runs)."""
    return decision.query and answered


def budget_queries(budget_pct: float, total_steps: int) -> int:
    """B = floor(b / 100 * N)."""
    return math.floor(budget_pct / 100.0 * total_steps + 1e-9)


class QueryGate:
    """One policy, its budget and its progress tracker, for one run."""

    def __init__(self, policy: QueryPolicy, budget_queries: int, total_steps: int, tracker: ProgressTracker,
                 rng: np.random.Generator) -> None:
        self.policy = policy
        self.budget_queries = budget_queries
        self.total_steps = total_steps
        self.tracker = tracker
        self.queries_used = 0
        policy.reset(rng)

    @property
    def remaining(self) -> int:
        """Queries left."""
        return self.budget_queries - self.queries_used

    def context(self, step: int, episode: int, t: int, obs: np.ndarray, proposal: np.ndarray,
                diagnostics: LearnerDiagnostics) -> StepContext:
        """The context of the coming step."""
        return StepContext(
            step=step, episode=episode, t=t, total_steps=self.total_steps, budget_total=self.budget_queries,
            budget_remaining=self.remaining, queries_used=self.queries_used,
            obs=(float(obs[0]), float(obs[1])), proposal=(float(proposal[0]), float(proposal[1])),
            diagnostics=diagnostics, progress=self.tracker.stats(),
        )

    def decide(self, ctx: StepContext) -> Decision:
        """Ask the policy; a query beyond the budget is refused here, whatever the policy says."""
        decision = self.policy.decide(ctx)
        if decision.query and self.remaining <= 0:
            decision = Decision(False, "budget_exhausted", decision.cooldown)
        if decision.query:
            self.queries_used += 1
        return decision

    def observe(self, reward: float, dist: float, episode_over: bool) -> None:
        """Feed the executed outcome of the step just decided."""
        self.tracker.observe(reward, dist, episode_over)


def build_gate(policy: QueryPolicy, config: QueryConfig, total_steps: int, seed: int) -> QueryGate:
    """The gate of one run or cell, the same online and in replay: budget B from ``config.budget_pct``, the
    progress tracker of ``config``, and the policy's random stream from ``seed``."""
    return QueryGate(policy, budget_queries(config.budget_pct, total_steps), total_steps,
                     ProgressTracker(config.progress, config.window),
                     np.random.default_rng(np.random.SeedSequence([seed, GATE_STREAM])))
