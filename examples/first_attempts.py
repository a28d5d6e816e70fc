"""An example query policy for the tutorial (docs/tutorial.md): ask the teacher on an episode's first attempt only,
then wait ``cooldown`` steps. The teacher shows where the cube is before the learner has tried; the learner's
own retries are left to it.

Load it with ``--policy first_attempts:FirstAttempts`` and this folder on the import path
(``PYTHONPATH=examples``).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from sparq_replay import Decision, QueryConfig, StepContext


class FirstAttempts:
    """Query on an episode's first attempt (``ctx.t == 0``) while budget remains, then wait ``cooldown`` steps."""

    reads_diagnostics: ClassVar[bool] = False  # the replay skips the critics' diagnostics for it
    reads_progress: ClassVar[bool] = False

    def __init__(self, config: QueryConfig) -> None:
        self.cooldown = config.cooldown
        self.wait = 0

    def reset(self, rng: np.random.Generator) -> None:
        self.wait = 0

    def decide(self, ctx: StepContext) -> Decision:
        if self.wait > 0:
            self.wait -= 1
            return Decision(False, "cooldown", self.wait)
        if ctx.t == 0 and ctx.budget_remaining > 0:
            self.wait = self.cooldown
            return Decision(True, "first_attempt", self.wait)
        return Decision(False, "later_attempt", 0)
