"""Policies for the replay engine: a non-causal greedy placement (hindsight) and a critic-uncertainty gate.

``hindsight`` looks at the whole log, so it cannot run online; it says so through ``causal = False`` and the
engine marks it as not achievable online wherever it is shown. ``uncertainty`` is causal and would run
online too.
"""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import numpy as np

from sparq_replay.config import QueryConfig
from sparq_replay.querying.base import Decision, StepContext


class Hindsight:
    """Queries the B steps with the largest logged counterfactual gain (oracle-branch minus learner-branch
    reward); ties go to the earlier step. Meant as a placement ceiling, not achievable online (docs/replay.md:
    measured, it is not a ceiling in held-out success here)."""

    causal: ClassVar[bool] = False
    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = False

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.chosen: set[int] = set()

    def prepare(self, gain: np.ndarray, budget_queries: int) -> None:
        """Pick the steps from the whole log's per-step gain (NaN where the oracle abstained)."""
        g = np.where(np.isnan(gain), -np.inf, gain)
        order = np.lexsort((np.arange(len(g)), -g))  # largest gain first, then earliest step
        self.chosen = {int(i) for i in order[:budget_queries] if np.isfinite(g[i])}

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def decide(self, ctx: StepContext) -> Decision:
        hit = ctx.step in self.chosen
        return Decision(hit, "hindsight" if hit else "")


class Placement:
    """Queries exactly the steps it is given (a cell's ``placement``): the candidates of the placement-ceiling
    search (``explain/ceiling.py``). Not achievable online: which steps to ask was chosen knowing how cells that
    asked there turned out."""

    causal: ClassVar[bool] = False
    reads_diagnostics: ClassVar[bool] = False
    reads_progress: ClassVar[bool] = False

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.chosen: frozenset[int] = frozenset()

    def place(self, steps: tuple[int, ...]) -> None:
        self.chosen = frozenset(steps)

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def decide(self, ctx: StepContext) -> Decision:
        hit = ctx.step in self.chosen
        return Decision(hit, "placed" if hit else "")


#: The placement policy by the name a cell gives it (a module path: it is no registry entry, so no frontier
#: grid includes it by default).
PLACEMENT = "sparq_replay.querying.offline:Placement"


class Uncertainty:
    """ThriftyDAgger-style: query when the critics disagree, |Q1 - Q2| of the learner's proposal above a
    threshold; the threshold is the running (1 - b/100) quantile of the disagreements seen so far (last
    ``gate_history`` steps, none before ``gate_warmup``), so the query rate tracks the budget b (times
    ``gate_rate_scale``); ``tune`` searches the three."""

    reads_diagnostics: ClassVar[bool] = True
    reads_progress: ClassVar[bool] = False

    def __init__(self, config: QueryConfig | None = None) -> None:
        self.config = config or QueryConfig()
        self.rate = min(1.0, max(0.0, self.config.gate_rate_scale * self.config.budget_pct / 100.0))
        self.history: deque[float] = deque(maxlen=self.config.gate_history)

    def reset(self, rng: np.random.Generator) -> None:
        self.history.clear()

    def decide(self, ctx: StepContext) -> Decision:
        gap = ctx.diagnostics.q_gap
        ready = len(self.history) >= self.config.gate_warmup
        threshold = float(np.quantile(np.asarray(self.history), 1.0 - self.rate)) if ready else np.inf
        self.history.append(gap)
        hit = ready and self.rate > 0 and gap > threshold
        return Decision(hit, "uncertain" if hit else "")
