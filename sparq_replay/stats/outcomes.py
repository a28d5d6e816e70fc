"""What an online verdict is judged on, declared once: the last held-out evaluation of a run, or the mean of its
last k (the steadier outcome; ``last4`` is the default of the online frontier and of ``tune``, chosen by
measurement: docs/online-frontier.md)."""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

import numpy as np


class Outcome(StrEnum):
    """A run's outcome: ``final`` (the last evaluation) or ``lastK`` (the mean of the last K)."""

    FINAL = "final"
    LAST2 = "last2"
    LAST3 = "last3"
    LAST4 = "last4"

    @property
    def last_k(self) -> int:
        """How many of the last evaluations it averages."""
        return 1 if self is Outcome.FINAL else int(self.value[4:])

    @property
    def words(self) -> str:
        """How a table names it."""
        return "final" if self is Outcome.FINAL else f"mean of the last {self.last_k} evaluations"

    @property
    def column(self) -> str:
        """The column of a run's outcomes that holds it."""
        return f"{self.value}_success"

    def of(self, successes: Sequence[float]) -> float:
        """The outcome of a run's held-out successes in step order (NaN without any)."""
        if not successes:
            return float("nan")
        return float(np.mean(successes[-self.last_k:]))
