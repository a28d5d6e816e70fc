"""Successive halving whose order of play follows the replay, calibrated online: the fallback when the replay
is a prior a user cannot trust as a screen.

Every candidate plays its first rung online; the replay only decides **when**. One job at a time (a candidate's
runs, every online seed, to its next rung), chosen by :meth:`PriorHalving.next_job`:

1. **a promotion**, the deepest rung first: a candidate that reached rung ``r`` goes on to ``r + 1`` as soon as it
   stands among the best ``ceil(n / reduction ** (r + 1))`` of all ``n`` candidates (the synchronous halving's
   quotas: 16 → 8 → 4). A candidate stands on its online value at rung ``r``, or at the deepest rung it reached
   if fewer; a candidate not yet played stands on its **calibrated prior**, ``a + b · replay``, the line fitted
   by least squares on the first-rung values of the candidates already played (the calibration is online: a
   replay that ranks backwards gets a negative ``b`` and is read backwards). Before ``MIN_FIT`` candidates have
   played there is no line, and an unplayed candidate stands above every played one (nothing is promoted yet);
2. else **the next first rung**, the unplayed candidate of the highest calibrated prior (before the line: of the
   highest replay score);
3. else the study is over; its pick is the best final value among the candidates that reached the end.

What the prior can and cannot do. Once every candidate has played its first rung no stand-in is left, so the
last decisions rest on online values only: any candidate the online values place within the quotas at every
rung reaches the end whatever the prior said, and a wrong prior **delays the winner but never drops it**. What
the order changes is *when* the winner is known, and how many candidates were promoted early on a stand-in's
word and would not have been later (the only steps a prior can add). It cannot save steps below the halving's
own: every first rung is played. Measured on complete curves by :func:`simulate_prior_halving`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

#: Candidates that must have played their first rung before the calibration line is fitted (two points always
#: fit a line exactly; three are the fewest with a residual).
MIN_FIT = 3


@dataclass(frozen=True)
class Job:
    """Play ``candidate``'s runs to ``rung`` (0: the first rung; the last: the end)."""

    candidate: int
    rung: int


@dataclass
class PriorHalving:
    """The schedule's state: each candidate's online values at the rungs it reached, and the replay prior."""

    prior: Mapping[int, float]
    """Each candidate's replay score (the order of play before the calibration line exists)."""
    rungs: int
    """Rungs including the end (the halving's pauses + 1)."""
    reduction: int = 2
    values: dict[int, list[float]] = field(default_factory=dict)
    """Online values at rungs 0, 1, ... as reached."""

    def __post_init__(self) -> None:
        if self.rungs < 1 or self.reduction < 2 or not self.prior:
            raise ValueError("a prior halving needs a prior, >= 1 rung and a reduction >= 2")

    def record(self, job: Job, value: float) -> None:
        have = self.values.setdefault(job.candidate, [])
        if len(have) != job.rung:
            raise ValueError(f"c{job.candidate} reported rung {job.rung} after {len(have)} rungs")
        have.append(float(value))

    def reached(self, candidate: int) -> int:
        """How many rungs the candidate has played (0: none)."""
        return len(self.values.get(candidate, ()))

    def line(self) -> tuple[float, float] | None:
        """The calibration ``online ≈ a + b · replay`` on the first-rung values so far (None: too few, or every
        played candidate has the same replay score)."""
        played = sorted(c for c in self.prior if self.reached(c))
        if len(played) < MIN_FIT:
            return None
        x = np.array([self.prior[c] for c in played], dtype=float)
        y = np.array([self.values[c][0] for c in played], dtype=float)
        if np.ptp(x) == 0 or not np.isfinite(x).all() or not np.isfinite(y).all():
            return None
        b, a = np.polyfit(x, y, 1)
        return float(a), float(b)

    def standing(self, candidate: int, rung: int, line: tuple[float, float] | None) -> float:
        """What a candidate stands on when rung ``rung``'s promotions are judged."""
        have = self.values.get(candidate, [])
        if have:
            v = have[min(rung, len(have) - 1)]
            return -math.inf if math.isnan(v) else v
        return math.inf if line is None else line[0] + line[1] * self.prior[candidate]

    def quota(self, rung: int) -> int:
        """How many candidates go on past ``rung``: the synchronous halving's ceil(n / reduction^(rung + 1))."""
        n = len(self.prior)
        for _ in range(rung + 1):
            n = max(1, math.ceil(n / self.reduction))
        return n

    def next_job(self) -> Job | None:
        """The next thing to play (None: the study is over)."""
        line = self.line()
        for rung in range(self.rungs - 2, -1, -1):
            waiting = [c for c in self.prior if self.reached(c) == rung + 1]
            if not waiting:
                continue
            stand = {c: self.standing(c, rung, line) for c in self.prior}
            order = sorted(self.prior, key=lambda c: (-stand[c], c))
            top = set(order[: self.quota(rung)])
            going = [c for c in order if c in top and c in waiting]
            if going:
                return Job(going[0], rung + 1)
        unplayed = [c for c in self.prior if not self.reached(c)]
        if not unplayed:
            return None
        if line is None:
            return Job(min(unplayed, key=lambda c: (-self.prior[c], c)), 0)
        return Job(min(unplayed, key=lambda c: (-(line[0] + line[1] * self.prior[c]), c)), 0)

    def pick(self) -> int | None:
        """The best final value among the candidates that reached the end (ties: the smaller number)."""
        done = [c for c in self.prior if self.reached(c) == self.rungs]
        return max(sorted(done), key=lambda c: self.values[c][-1]) if done else None


@dataclass(frozen=True)
class PriorRun:
    """A prior halving replayed on complete curves: its pick, its online steps in all, the steps spent when its
    pick reached the end (when the answer was known), and the candidates it took to the end."""

    pick: int
    steps: int
    steps_to_pick: int
    finished: tuple[int, ...]
    jobs: int


def simulate_prior_halving(curves: Mapping[int, Sequence[float]], prior: Mapping[int, float], reduction: int,
                           stops: Sequence[int], runs_per_candidate: int) -> PriorRun:
    """The prior halving on complete curves (``curves[c][j]``: candidate c's value at rung j, the last the final;
    ``stops``: each rung's step, the last the run's length), one job at a time; a job's steps are every seed's
    steps from its last rung to this one."""
    state = PriorHalving(dict(prior), len(stops), reduction)
    spent, jobs, when = 0, 0, {}
    while (job := state.next_job()) is not None:
        start = stops[job.rung - 1] if job.rung else 0
        spent += runs_per_candidate * (stops[job.rung] - start)
        jobs += 1
        state.record(job, curves[job.candidate][job.rung])
        if job.rung == len(stops) - 1:
            when[job.candidate] = spent
    pick = state.pick()
    assert pick is not None  # every candidate plays its first rung and the quotas are >= 1: one reaches the end
    return PriorRun(pick, spent, when[pick], tuple(sorted(when)), jobs)

