"""Successive halving whose order of play follows the replay, calibrated online: the fallback when the replay
is a prior a user cannot trust as a screen.

Every candidate plays its first rung online; the replay only decides **when**. One job at a time (a candidate's
runs, every online seed, to its next rung), chosen by :meth:`PriorHalving.next_job`:

1. **a promotion**, the deepest rung first: the synchronous halving (``confirm.halve``, the quotas ``ceil(n /
   reduction ** (r + 1))``: 16 → 8 → 4) run on what is known, with a stand-in where nothing is — a candidate not yet
   played stands on its **calibrated prior**, the upper end of the 95 % prediction interval of ``a + b · replay``,
   the line fitted by least squares on the first-rung values of the candidates already played (the calibration is
   online: a replay that ranks backwards gets a negative ``b`` and is read backwards; a replay that says nothing gets
   wide intervals, and its stand-ins promote nobody early); a candidate played but not yet at a rung stands above
   everyone there (its value could be anything); before ``MIN_FIT`` candidates have played there is no line and every
   unplayed candidate stands above everyone too. A candidate that halving would take past a rung it has played goes
   on now (the best first);
2. else **the next first rung**, the unplayed candidate highest on the line (before the line: of the highest
   replay score);
3. else the study is over; its pick is the best final value among the candidates that reached the end.

What the prior can and cannot do. Stand-ins replace only what nobody has measured, so once every first rung is
played the halving on what is known is the halving itself, and the study ends only when every candidate that
halving takes to a rung has played it: whatever the prior, **the synchronous halving's candidates all reach
their rungs, its pick among them** (a wrong prior delays the winner but never drops it), and with no prior (a flat
one) the schedule spends exactly the halving's steps. What a prior changes is the order — *when* the winner is
known — and, where its stand-ins were wrong, the promotions made early on their word that the halving would not
have made (the only steps a prior can add). It cannot save steps below the halving's own.
Measured on complete curves by :func:`simulate_prior_halving`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import t as student_t

from sparq_replay.tune.confirm import halve

#: Candidates that must have played their first rung before the calibration line is fitted (two points always
#: fit a line exactly; three are the fewest with a residual).
MIN_FIT = 3


#: The level of the prediction interval whose upper end an unplayed candidate stands on: a stand-in is a value the
#: candidate could plausibly reach, not the line's guess, so that a noisy calibration delays promotions rather
#: than making wrong ones (chosen by that reason before the second log's study had a result; the point stand-in,
#: level 0, is measured beside it).
STAND_IN_LEVEL = 0.95


@dataclass(frozen=True)
class Calibration:
    """The least-squares line ``online ≈ a + b · replay`` over the first rungs played, and its residual spread."""

    a: float
    b: float
    n: int
    x_mean: float
    sxx: float
    s: float
    t: float
    """The two-sided t quantile of the prediction interval at ``n - 2`` degrees of freedom (0: no interval)."""

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, level: float) -> Calibration:
        b, a = np.polyfit(x, y, 1)
        resid = y - (a + b * x)
        n = len(x)
        s = float(np.sqrt(resid @ resid / (n - 2))) if n > 2 else math.inf
        t = float(student_t.ppf(0.5 + level / 2, n - 2)) if level > 0 and n > 2 else 0.0
        return cls(float(a), float(b), n, float(x.mean()), float(((x - x.mean()) ** 2).sum()), s, t)

    def predict(self, x: float) -> float:
        return self.a + self.b * x

    def stand_in(self, x: float) -> float:
        """The upper end of the prediction interval for a new candidate of replay score ``x`` (the line itself
        without an interval)."""
        if self.t == 0:
            return self.predict(x)
        return self.predict(x) + self.t * self.s * math.sqrt(1 + 1 / self.n + (x - self.x_mean) ** 2 / self.sxx)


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
    level: float = STAND_IN_LEVEL
    """An unplayed candidate stands on the upper end of the calibration line's prediction interval at this level
    (0: on the line itself)."""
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

    def line(self) -> Calibration | None:
        """The calibration ``online ≈ a + b · replay`` on the first-rung values so far (None: too few, or every
        played candidate has the same replay score)."""
        played = sorted(c for c in self.prior if self.reached(c))
        if len(played) < MIN_FIT:
            return None
        x = np.array([self.prior[c] for c in played], dtype=float)
        y = np.array([self.values[c][0] for c in played], dtype=float)
        if np.ptp(x) == 0 or not np.isfinite(x).all() or not np.isfinite(y).all():
            return None
        return Calibration.fit(x, y, self.level)

    def standing(self, candidate: int, rung: int, line: Calibration | None) -> float:
        """What a candidate stands on at rung ``rung``: its online value there; not measured there, +inf if it
        has played (its value there could be anything) and its calibrated stand-in if it has not (+inf before the
        line exists). Only a candidate nobody has measured is ever stood in for."""
        have = self.values.get(candidate, [])
        if len(have) > rung:
            return -math.inf if math.isnan(have[rung]) else have[rung]
        if have or line is None:
            return math.inf
        return line.stand_in(self.prior[candidate])

    def fields(self, line: Calibration | None) -> list[list[int]]:
        """The synchronous halving (``confirm.halve``, the pruner's own) on what is known, stand-ins where it is
        not: the candidates at each rung (``fields[0]`` all of them, ``fields[r + 1]`` those the halving keeps of
        ``fields[r]`` at rung r), each best standing first. With every value in, these are the halving's own."""
        out = [sorted(self.prior)]
        for rung in range(self.rungs - 1):
            stand = {c: self.standing(c, rung, line) for c in out[-1]}
            out.append(sorted(halve(stand, self.reduction), key=lambda c: (-stand[c], c)))
        return out

    def next_job(self) -> Job | None:
        """The next thing to play (None: the study is over): the deepest promotion the halving on what is known
        asks for (the best standing first), else the next first rung in the prior's order."""
        line = self.line()
        fields = self.fields(line)
        for rung in range(self.rungs - 2, -1, -1):
            going = [c for c in fields[rung + 1] if self.reached(c) == rung + 1]  # played rung, not rung + 1
            if going:
                return Job(going[0], rung + 1)
        unplayed = [c for c in self.prior if not self.reached(c)]
        if not unplayed:
            return None
        if line is None:
            return Job(min(unplayed, key=lambda c: (-self.prior[c], c)), 0)
        return Job(min(unplayed, key=lambda c: (-line.predict(self.prior[c]), c)), 0)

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
                           stops: Sequence[int], runs_per_candidate: int, level: float = STAND_IN_LEVEL) -> PriorRun:
    """The prior halving on complete curves (``curves[c][j]``: candidate c's value at rung j, the last the final;
    ``stops``: each rung's step, the last the run's length), one job at a time; a job's steps are every seed's
    steps from its last rung to this one."""
    state = PriorHalving(dict(prior), len(stops), reduction, level)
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

