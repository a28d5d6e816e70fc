"""The replay frontier's names that a command line needs without loading the replay (torch, the learners): the
default policies, the budget-free ones, and its error. ``replay.frontier`` re-exports them."""

from __future__ import annotations

DEFAULT_POLICIES = ("no_oracle", "random", "always", "sparq", "uncertainty", "hindsight")
BUDGET_FREE = ("no_oracle",)


class FrontierError(ValueError):
    """A frontier cannot be planned or resumed as asked."""
