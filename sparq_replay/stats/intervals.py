"""Statistics over seeds, in one place: means with 95 % bootstrap intervals, differences paired by seed, the
verdict rule that turns an interval into words, the Pareto front, and the one formatter of "mean [low, high]".

Every table, report and terminal line that prints an interval prints it with :func:`format_interval`, and every
comparison that says "better", "agrees" or "optimistic" says it through :func:`judge` or :func:`replay_verdict`
(the rule is written out in ``docs/explain.md``, "Verdicts", and tested on both sides of each threshold).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

#: Fewer seeds than this and a bootstrap interval says little; the outputs say so.
MIN_SEEDS_FOR_CI = 5
#: A difference in held-out success smaller than this is one that would not change a user's choice of policy.
MARGIN = 0.1
#: The policy every other is judged against (the verdicts, rliable's probability of improvement).
BASELINE = "random"
#: The method names an :class:`Interval` carries.
BOOTSTRAP = "percentile bootstrap"

R = TypeVar("R", bound=Mapping[str, Any])
"""A table row of any shape (a dict, a TypedDict)."""


class Interval(tuple):
    """A mean and its 95 % interval over ``n`` values, with the ``method`` that made it: ``Interval(mean, low, high,
    n, method)``. It unpacks, indexes and compares as the ``(mean, low, high)`` the library returned before it had
    a type (so ``judge(*interval)`` and a JSON list keep working); ``n`` and ``method`` ride along. Frozen."""

    _fields = ("mean", "low", "high")  # dataclasses.asdict rebuilds it as a namedtuple: Interval(mean, low, high)
    n: int
    """How many values (seeds) it rests on."""
    method: str
    """'t' (Student's t, fixed n), 'percentile bootstrap', 'anytime-valid' or 'group-sequential repeated'."""

    def __new__(cls, mean: float, low: float, high: float, n: int = 0, method: str = "") -> Interval:
        self = super().__new__(cls, (mean, low, high))
        object.__setattr__(self, "n", int(n))
        object.__setattr__(self, "method", method)
        return self

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("an Interval is frozen")

    def __reduce__(self) -> tuple:
        return Interval, (*self, self.n, self.method)

    @property
    def mean(self) -> float:
        return self[0]

    @property
    def low(self) -> float:
        return self[1]

    @property
    def high(self) -> float:
        return self[2]

    def __repr__(self) -> str:
        return f"Interval(mean={self[0]!r}, low={self[1]!r}, high={self[2]!r}, n={self.n}, method={self.method!r})"


def _finite(values: Sequence[float]) -> np.ndarray:
    return np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)


def _too_few(x: np.ndarray, method: str) -> Interval:
    """No interval: (NaN, NaN, NaN) for no value, (v, NaN, NaN) for one."""
    return Interval(float(x.mean()) if len(x) else math.nan, math.nan, math.nan, len(x), method)


def t_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """Mean and Student's t interval over the values (fixed n: the seeds were chosen before looking).

    Its coverage is measured in ``tests/test_group_sequential.py`` at n = 3..20 on normal and skewed-Beta paired
    differences (at least 0.945 within Monte Carlo error, where the percentile bootstrap covers 0.73 at n = 3 and
    0.91 at n = 10; on 5-seed real pairs resampled both under-cover, ``docs/statistics.md``). One value gives
    (v, NaN, NaN); NaN values are left out.
    """
    x = _finite(values)
    if len(x) < 2:
        return _too_few(x, "t")
    mean = float(x.mean())
    from scipy.stats import t as student_t

    half = float(student_t.isf((1 - confidence) / 2, len(x) - 1)) * float(x.std(ddof=1)) / math.sqrt(len(x))
    return Interval(mean, mean - half, mean + half, len(x), "t")


def mean_ci(values: Sequence[float], confidence: float = 0.95, seed: int = 0) -> Interval:
    """Mean and a percentile-bootstrap CI (scipy.stats.bootstrap, 10,000 resamples) over the values.

    One value gives (v, NaN, NaN); identical values give a zero-width interval; NaN values are left out.
    The replay's summaries use it; a verdict of online runs uses :func:`t_interval` (the bootstrap under-covers
    at the seed counts of online runs, measured).
    """
    x = _finite(values)
    if len(x) < 2:
        return _too_few(x, BOOTSTRAP)
    mean = float(x.mean())
    if np.ptp(x) == 0:
        return Interval(mean, mean, mean, len(x), BOOTSTRAP)
    from scipy.stats import bootstrap  # here: scipy.stats takes 2 s to import, and most commands never need it

    res = bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=10_000, method="percentile",
                    rng=np.random.default_rng(seed))
    return Interval(mean, float(res.confidence_interval.low), float(res.confidence_interval.high), len(x), BOOTSTRAP)


#: The method of a summary's success interval: a Wilson score interval of the mean success over seeds, its
#: effective number of trials read from the seeds' spread (a quasi-binomial model: each seed's success rate is a
#: proportion whose mean is the cell's, its variance what the seeds show) and its z from Student's t at n - 1.
WILSON = "wilson over seeds"
#: The summary columns that are proportions in [0, 1] (the others get the t interval).
PROPORTIONS = ("success_rate", "first_attempt_success")


def proportion_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """Mean of proportions (held-out success rates over seeds) and its Wilson-score interval (:data:`WILSON`).

    Where the t interval is symmetric and runs past 1 near the ceiling, this one is pulled inward by the bound, as
    the data are. Its coverage is measured in ``tests/test_summary_intervals.py`` (simulated success rates over 50 cubes, seeds
    drawn around the cell's mean with the spread the quick log's cells show and wider, n = 3, 5, 10, 20): at least
    0.945 for mean success in [0.1, 0.9]; at 0.95 it covers 0.94 (0.92 with twice the spread), where the t interval
    covers 0.88 and the percentile bootstrap it replaces 0.71-0.74 at 3 seeds (docs/statistics.md). Identical values
    give a zero-width interval, one value (v, NaN, NaN); NaN values are left out."""
    x = _finite(values)
    if len(x) < 2:
        return _too_few(x, WILSON)
    if np.any((x < 0) | (x > 1)):
        raise ValueError("proportion_interval takes proportions in [0, 1]")
    n, mean = len(x), float(x.mean())
    var = float(x.var(ddof=1)) / n
    if var == 0:
        return Interval(mean, mean, mean, n, WILSON)
    from scipy.stats import t as student_t

    z = float(student_t.isf((1 - confidence) / 2, n - 1))
    trials = mean * (1 - mean) / var  # the effective number of trials (values differ, so 0 < mean < 1)
    denom = 1 + z * z / trials
    centre = (mean + z * z / (2 * trials)) / denom
    half = z * math.sqrt(mean * (1 - mean) / trials + z * z / (4 * trials * trials)) / denom
    return Interval(mean, max(0.0, centre - half), min(1.0, centre + half), n, WILSON)


def summary_interval(column: str, values: Sequence[float]) -> Interval:
    """The interval of a summary over seeds (a frontier's ``summary``, its chart, Table 1): a proportion's
    (:func:`proportion_interval`) for the columns of :data:`PROPORTIONS`, Student's t for the others."""
    return proportion_interval(values) if column in PROPORTIONS else t_interval(values)


def by_seed(rows: Iterable[Mapping[str, Any]], value: str, **where: Any) -> dict[int, float]:
    """seed -> ``row[value]`` over the rows whose fields equal ``where`` (e.g. ``policy="random"``)."""
    return {int(r["seed"]): r[value] for r in rows if all(r[k] == v for k, v in where.items())}


@dataclass(frozen=True)
class Paired:
    """The mean of a - b over the seeds both sides have, its 95 % bootstrap interval, and how many seeds."""

    mean: float
    low: float
    high: float
    seeds: int

    @property
    def interval(self) -> tuple[float, float, float]:
        return (self.mean, self.low, self.high)


def paired(a: Mapping[int, float], b: Mapping[int, float]) -> Paired:
    """a - b paired by seed (the seeds both have), with its bootstrap interval."""
    seeds = sorted(set(a) & set(b))
    return Paired(*mean_ci([a[s] - b[s] for s in seeds]), len(seeds))


def pareto_mask(cost: Sequence[float], value: Sequence[float]) -> list[bool]:
    """True for points no other point dominates (cost no higher and value no lower, one strictly)."""
    c, v = np.asarray(cost, dtype=float), np.asarray(value, dtype=float)
    out = []
    for i in range(len(c)):
        dominated = np.any((c <= c[i]) & (v >= v[i]) & ((c < c[i]) | (v > v[i])))
        out.append(not bool(dominated) and not math.isnan(v[i]))
    return out


def _missing(x: float | None) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def format_number(x: float | None, digits: int = 3, signed: bool = False) -> str:
    """One number as every output prints it: ``digits`` decimals, a sign when asked, 'n/a' when missing."""
    if _missing(x):
        return "n/a"
    return f"{x:+.{digits}f}" if signed else f"{x:.{digits}f}"


def format_interval(mean: float | None, low: float | None, high: float | None, digits: int = 3,
                    signed: bool = False, label: str = "") -> str:
    """'0.820 [0.778, 0.858]': the one way an interval is printed. ``signed`` (a difference) signs the mean and
    both ends; ``label`` goes inside the bracket (e.g. '95 % CI '). A missing interval (one seed) prints
    '[n/a]' after the mean, a missing mean 'n/a'."""
    if _missing(mean):
        return "n/a"
    centre = format_number(mean, digits, signed)
    if _missing(low) or _missing(high):
        return f"{centre} [n/a]"
    return f"{centre} [{label}{format_number(low, digits, signed)}, {format_number(high, digits, signed)}]"


# -- the verdict rule ------------------------------------------------------------------------------------------
VerdictKind = Literal["better by more than the margin", "better", "worse by more than the margin", "worse",
                      "equivalent", "undecided", "too few seeds"]


@dataclass(frozen=True)
class Verdict:
    """A difference (policy minus baseline) judged from its 95 % interval by :func:`judge`."""

    kind: VerdictKind
    """'equivalent': inside the margin; 'undecided': the interval spans zero and reaches past the margin;
    'too few seeds': no interval."""
    mean: float
    low: float
    high: float

    @property
    def significant(self) -> bool:
        """The interval excludes zero."""
        return self.kind.startswith(("better", "worse"))

    @property
    def numbers(self) -> str:
        """The mean and its interval, signed, as sentences print them."""
        return format_interval(self.mean, self.low, self.high, digits=2, signed=True, label="95 % CI ")

    def direction(self, above: str, below: str, level: str, undecided: str) -> str:
        """The verdict in the caller's words: ``above`` (interval above zero), ``below``, ``level`` (within the
        margin), ``undecided``; with one seed, that it has too few."""
        if self.kind.startswith("better"):
            return above
        if self.kind.startswith("worse"):
            return below
        if self.kind == "equivalent":
            return level
        return undecided if self.kind == "undecided" else "too few seeds for an interval"

    def text(self, name: str, baseline: str) -> str:
        """``name`` against ``baseline`` in words, with the numbers."""
        words = {
            "better by more than the margin": f"beats {baseline} by more than {MARGIN:g}",
            "better": f"beats {baseline} (not shown to be by more than {MARGIN:g})",
            "worse by more than the margin": f"does worse than {baseline} by more than {MARGIN:g}",
            "worse": f"does significantly worse than {baseline}",
            "equivalent": f"is within {MARGIN:g} of {baseline}",
            "undecided": f"is not told apart from {baseline} by these seeds",
            "too few seeds": f"against {baseline}: too few seeds for an interval",
        }[self.kind]
        return f"{name} {words} ({self.numbers})"


def judge(mean: float, low: float, high: float) -> Verdict:
    """The rule: a difference's 95 % interval [low, high] against zero and against +-:data:`MARGIN`. Every label
    is read from the interval alone, so each has the interval's error control (a point estimate past the margin
    is not enough):

    * low > 0: better; *by more than the margin* when low > MARGIN;
    * high < 0: worse; *by more than the margin* when high < -MARGIN;
    * -MARGIN < low and high < MARGIN (and zero inside): equivalent;
    * otherwise undecided; a NaN interval (one seed): too few seeds.
    """
    if math.isnan(mean) or math.isnan(low) or math.isnan(high):
        return Verdict("too few seeds", mean, low, high)
    if low > 0:
        return Verdict("better by more than the margin" if low > MARGIN else "better", mean, low, high)
    if high < 0:
        return Verdict("worse by more than the margin" if high < -MARGIN else "worse", mean, low, high)
    if low > -MARGIN and high < MARGIN:
        return Verdict("equivalent", mean, low, high)
    return Verdict("undecided", mean, low, high)


ReplayVerdict = Literal["optimistic", "agrees", "pessimistic", "too few seeds"]


def replay_verdict(low: float, high: float) -> ReplayVerdict:
    """A replay's error (replay - online): 'agrees' when its interval holds 0, 'optimistic' above, 'pessimistic'
    below."""
    if math.isnan(low) or math.isnan(high):
        return "too few seeds"
    return "optimistic" if low > 0 else "pessimistic" if high < 0 else "agrees"


def grouped(rows: Sequence[R], keys: Sequence[str]) -> list[tuple[tuple[Any, ...], list[R]]]:
    """The rows grouped by the values of their ``keys`` columns, groups in key order, rows in their order within
    each group (the rows themselves, not copies)."""
    groups: dict[tuple[Any, ...], list[R]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    return sorted(groups.items(), key=lambda kv: kv[0])
