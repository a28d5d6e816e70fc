"""The progress proxy J_t behind SPARQ's Delta J_t and its "no improvement for P steps".

Two proxies, as in the paper: ``return``, the mean return of the last ``window`` completed episodes (updated at
each episode's end); ``dist``, minus the mean grasp distance of the last ``window`` executed steps (updated
every step). Only executed steps feed it: on a queried step, the oracle branch's outcome.
"""

from __future__ import annotations

import math
from collections import deque

from sparq_replay.errors import InputError
from sparq_replay.querying.base import ProgressStats

#: J must beat its best by more than this to count as an improvement.
MIN_IMPROVEMENT = 1e-9


class ProgressTracker:
    """Maintains J_t, Delta J_t, best J and steps since improvement from executed outcomes."""

    def __init__(self, proxy: str, window: int) -> None:
        if proxy not in ("return", "dist"):
            raise InputError(f"unknown progress proxy {proxy!r}")
        self.proxy = proxy
        self.values: deque[float] = deque(maxlen=window)
        self.j = math.nan
        self.delta_j = 0.0
        self.best_j = math.nan
        self.since_improvement = 0
        self.episodes_done = 0
        self._episode_return = 0.0

    def stats(self) -> ProgressStats:
        """The current statistics, as the next step's policy will see them."""
        return ProgressStats(self.j, self.delta_j, self.best_j, self.since_improvement, self.episodes_done)

    def observe(self, reward: float, dist: float, episode_over: bool) -> None:
        """Feed one executed step's outcome."""
        self.since_improvement += 1
        self._episode_return += reward
        if self.proxy == "dist":
            self._push(-dist)
        if episode_over:
            self.episodes_done += 1
            if self.proxy == "return":
                self._push(self._episode_return)
            self._episode_return = 0.0

    def _push(self, value: float) -> None:
        self.values.append(value)
        if len(self.values) < (self.values.maxlen or 1):
            return
        new_j = sum(self.values) / len(self.values)
        self.delta_j = 0.0 if math.isnan(self.j) else new_j - self.j
        self.j = new_j
        if math.isnan(self.best_j) or new_j > self.best_j + MIN_IMPROVEMENT:
            self.best_j = new_j
            self.since_improvement = 0
