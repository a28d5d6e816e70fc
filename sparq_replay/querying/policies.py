"""The paper's four query policies: no oracle, random, always, SPARQ (Algorithm 1)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from sparq_replay.config import QueryConfig
from sparq_replay.querying.base import Decision, StepContext


class _Constant:
    """A policy whose answer never changes: no state, no randomness."""

    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = False
    decision = Decision(False)

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def decide(self, ctx: StepContext) -> Decision:
        return self.decision


class NoOracle(_Constant):
    """pi_q(s) = 0: plain RL."""

    decision = Decision(False)


class Always(_Constant):
    """pi_q(s) = 1: queries every step until the budget is spent ("immediately exhausts the budget")."""

    decision = Decision(True, "always")


class RandomQuery:
    """pi_q(s) ~ Bernoulli(p): one uniform draw per step, whether or not budget remains."""

    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = False

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.p = self.config.random_p
        self.rng = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def decide(self, ctx: StepContext) -> Decision:
        hit = bool(self.rng.random() < self.p)
        return Decision(hit, "random" if hit else "")


class Sparq:
    """SPARQ, Algorithm 1: query when Delta J_t < -eps_worsen or J has not improved for P steps,
    only if the cooldown is 0 and budget remains; a query resets the cooldown to C."""

    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = True

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.patience = self.config.patience
        self.eps = self.config.worsen_eps
        self.cooldown_steps = self.config.cooldown
        self.cooldown = 0

    def reset(self, rng: np.random.Generator) -> None:
        self.cooldown = 0

    def decide(self, ctx: StepContext) -> Decision:
        if self.cooldown > 0:
            self.cooldown -= 1
            return Decision(False, "cooldown", self.cooldown)
        worsening = ctx.progress.delta_j < -self.eps
        stagnant = ctx.progress.steps_since_improvement >= self.patience
        if ctx.budget_remaining > 0 and (worsening or stagnant):
            self.cooldown = self.cooldown_steps
            return Decision(True, "worsening" if worsening else "stagnation", self.cooldown)
        return Decision(False, "", self.cooldown)
