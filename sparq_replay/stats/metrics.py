"""The Table 1 metrics, defined once, for online runs and replay cells alike.

* Budget % (steps): queries / steps x 100.
* Budget % (per episode): (queries / episodes) / max_attempts x 100 -- queries per episode against the nominal
  per-episode budget of one query per attempt (the paper's Table 1: `always` 26.6 % = 1.33 / 5).
* Cost-adjusted return: 100 x (sum of executed env rewards r - c x queries) / episodes, i.e. per 100 training
  episodes. The paper does not state its scale; ours is per 100 episodes of our shaped reward, so only the
  ordering of methods compares with the paper's numbers, not the values.
* Queries / success: queries / successful training episodes (steps, for a replay stream).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BudgetMetrics:
    """The budget and cost columns of Table 1."""

    budget_pct_steps: float
    budget_pct_episode: float
    cost_adj_return: float
    queries_per_success: float


def budget_metrics(total_reward: float, queries: int, successes: int, episodes: int, steps: int,
                   max_attempts: int, query_cost: float) -> BudgetMetrics:
    """Table 1's budget columns from a training stream's totals."""
    episodes = max(episodes, 1)
    return BudgetMetrics(
        budget_pct_steps=100.0 * queries / max(steps, 1),
        budget_pct_episode=100.0 * (queries / episodes) / max_attempts,
        cost_adj_return=100.0 * (total_reward - query_cost * queries) / episodes,
        queries_per_success=queries / successes if successes else (0.0 if queries == 0 else math.nan),
    )
