"""The explainer's interventions: query policies that differ from one another in one thing, where labels go.

Each ``_Spread`` policy places random labels on its *eligible* steps only, at the rate that spends the budget
evenly over the eligible steps expected to remain (p = queries left / eligible steps expected from here on,
capped at 1), so that arms that differ in which steps are eligible spend about the same number of labels over the
same span of training. One uniform draw per eligible step, from the gate's seeded stream.

* when in an episode: ``first-attempts`` (attempt index 0), ``late-attempts`` (the fourth attempt and later) and
  ``any-attempt`` (every step: the control);
* when in training: ``front-loaded`` (the first :data:`WINDOW` of the steps), ``back-loaded`` (the last
  :data:`WINDOW`), against ``any-attempt``;
* ``sparq-first``: SPARQ (Algorithm 1) whose queries are placed on first attempts only (its cooldown runs on every
  step, a trigger on a later attempt places nothing).

They are not in the frontier's default set; ``sparq-replay explain --interventions`` runs them online
(``explain/interventions.py``), and any command takes them by name.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from sparq_replay.config import QueryConfig
from sparq_replay.querying.base import Decision, StepContext
from sparq_replay.querying.policies import Sparq

LATE = 3
"""The first attempt index counted as late (0-based: the fourth attempt)."""
WINDOW = 0.2
"""The share of training a front- or back-loaded arm's labels fall in."""


class _Spread:
    """Random labels on eligible steps at the rate that spends the budget evenly over them."""

    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = False
    reason: ClassVar[str] = "spread"

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.rng = np.random.default_rng(0)
        self.seen = 0
        self.eligible_seen = 0

    def reset(self, rng: np.random.Generator) -> None:
        self.rng, self.seen, self.eligible_seen = rng, 0, 0

    def eligible(self, ctx: StepContext) -> bool:
        return True

    def eligible_left(self, ctx: StepContext) -> float:
        """Eligible steps expected from this one on (this one included): the remaining steps times the share of
        eligible steps so far (with one of each assumed, so that the first steps do not divide by zero)."""
        share = (self.eligible_seen + 1) / (self.seen + 2)
        return share * (ctx.total_steps - ctx.step)

    def decide(self, ctx: StepContext) -> Decision:
        self.seen += 1
        if not self.eligible(ctx):
            return Decision(False)
        self.eligible_seen += 1
        p = min(1.0, ctx.budget_remaining / max(self.eligible_left(ctx), 1.0))
        hit = bool(self.rng.random() < p)
        return Decision(hit, self.reason if hit else "")


class AnyAttempt(_Spread):
    """Every step eligible: the control of both interventions."""

    reason = "any attempt"

    def eligible_left(self, ctx: StepContext) -> float:
        return float(ctx.total_steps - ctx.step)


class FirstAttempts(_Spread):
    """Labels on first attempts only."""

    reason = "first attempt"

    def eligible(self, ctx: StepContext) -> bool:
        return ctx.t == 0


class LateAttempts(_Spread):
    """Labels on the fourth attempt and later only."""

    reason = "late attempt"

    def eligible(self, ctx: StepContext) -> bool:
        return ctx.t >= LATE


class _Window(_Spread):
    """Labels on a window of training steps [lo, hi) x total steps only."""

    lo: ClassVar[float] = 0.0
    hi: ClassVar[float] = 1.0

    def _bounds(self, ctx: StepContext) -> tuple[int, int]:
        return round(self.lo * ctx.total_steps), round(self.hi * ctx.total_steps)

    def eligible(self, ctx: StepContext) -> bool:
        lo, hi = self._bounds(ctx)
        return lo <= ctx.step < hi

    def eligible_left(self, ctx: StepContext) -> float:
        return float(self._bounds(ctx)[1] - ctx.step)


class FrontLoaded(_Window):
    """Labels in the first WINDOW of training only."""

    reason = "front-loaded"
    hi = WINDOW


class BackLoaded(_Window):
    """Labels in the last WINDOW of training only."""

    reason = "back-loaded"
    lo = 1.0 - WINDOW


class SparqFirst(Sparq):
    """SPARQ with its queries placed on first attempts only."""

    def decide(self, ctx: StepContext) -> Decision:
        if ctx.t == 0:
            return super().decide(ctx)
        if self.cooldown > 0:
            self.cooldown -= 1
        return Decision(False, "not a first attempt", self.cooldown)


INTERVENTIONS = {
    "any-attempt": AnyAttempt,
    "first-attempts": FirstAttempts,
    "late-attempts": LateAttempts,
    "front-loaded": FrontLoaded,
    "back-loaded": BackLoaded,
    "sparq-first": SparqFirst,
}
