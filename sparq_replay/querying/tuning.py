"""A query policy at a budget: the one definition that ``collect --budget``, the replay's cells and
``validate`` share, so that an online run and the replay cell that estimates it ask under the same rule.

At budget b % (of the run's steps) the hard cap is B = floor(b / 100 * N) and:

* ``random`` queries with probability p = b / 100, so that its rate tracks the budget instead of spending it
  in the first steps (a campaign's own ``random_p``, e.g. 0.25, would be gone after N * b / 25 steps);
* ``sparq`` keeps its patience and worsening threshold; its cooldown C follows the paper's rate rule when
  ``sparq_tuning`` is ``"rate"`` (while stagnant SPARQ queries every C + 1 steps, so C = round(100 / b) - 1),
  or stays the base config's C when it is ``"fixed"``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from enum import StrEnum
from typing import Any

from sparq_replay.config import ConfigError, QueryConfig, budget_problem


class SparqTuning(StrEnum):
    """How a budget sets SPARQ's cooldown: by the paper's rate rule, or left at the config's value."""

    RATE = "rate"
    FIXED = "fixed"


SPARQ_TUNINGS = tuple(t.value for t in SparqTuning)


COOLDOWN_CAP = 10**9
"""SPARQ's cooldown for a vanishing budget: longer than any run (100 / b overflows a float below b ~ 1e-306)."""


def sparq_cooldown_for(budget_pct: float) -> int:
    """The paper's tuning rule: C = round(100 / b) - 1, so that SPARQ's stagnant query rate tracks b (at most
    :data:`COOLDOWN_CAP`)."""
    if budget_pct <= 0:
        return 0
    return max(0, round(min(100.0 / budget_pct, COOLDOWN_CAP + 1)) - 1)


def query_config_for(base: QueryConfig, budget_pct: float, sparq_tuning: str = "rate") -> QueryConfig:
    """``base`` with the budget b %: random's p = b / 100, SPARQ's C by ``sparq_tuning``."""
    if sparq_tuning not in SPARQ_TUNINGS:
        raise ConfigError(f"sparq tuning must be one of {', '.join(SPARQ_TUNINGS)}, got {sparq_tuning!r}")
    if problem := budget_problem(budget_pct):
        raise ConfigError(problem)
    changes: dict[str, Any] = {"budget_pct": budget_pct, "random_p": min(1.0, budget_pct / 100.0)}
    if sparq_tuning == "rate":
        changes["cooldown"] = sparq_cooldown_for(budget_pct)
    return dataclasses.replace(base, **changes)


def with_settings(config: QueryConfig, settings: tuple[tuple[str, Any], ...] | dict[str, Any]) -> QueryConfig:
    """``config`` with some of its fields set (``tune``'s candidates; applied after the budget rule, so a tuned
    cooldown is the candidate's own). An unknown field is a :class:`ConfigError`."""
    changes = dict(settings)
    if not changes:
        return config
    known = {f.name for f in dataclasses.fields(QueryConfig)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ConfigError(f"not a query setting: {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    return dataclasses.replace(config, **changes)


def query_digest(settings: tuple[tuple[str, Any], ...] | dict[str, Any]) -> str:
    """A short stable name for a set of query settings (a cell's or a run's folder name carries it)."""
    text = json.dumps(sorted(dict(settings).items()), default=str)
    return hashlib.blake2b(text.encode(), digest_size=5).hexdigest()
