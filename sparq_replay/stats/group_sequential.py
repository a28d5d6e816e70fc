"""Group-sequential designs: a few planned looks, alpha spent across them, repeated confidence intervals.

A design fixes, before any run, the seed counts at which a paired difference is looked at (``looks``, e.g. 10,
20, 30, 40) and how the 5 % error is spent across them (Lan & DeMets 1983): the O'Brien–Fleming type spends
almost nothing early (on each side ``alpha*(t) = 2 - 2 Phi(z_{alpha*/2} / sqrt t)`` with ``alpha* = alpha/2``, the
form of Lan & DeMets and of ``ldbounds``/``gsDesign`` for a symmetric two-sided design), the Pocock type
``alpha(t) = alpha log(1 + (e - 1) t)`` evenly. The two-sided z boundaries ``c_k`` are found by the standard
recursive numerical integration of Armitage, McPherson & Rowe (1969) (Jennison & Turnbull 2000, ch. 19): the
sub-density of the score ``S_k = W(t_k)`` on the continuation region is carried from look to look on a grid and
each ``c_k`` solves ``P(first crossing at look k) = alpha(t_k) - alpha(t_{k-1})``. ``tests/test_group_sequential.py``
checks them against published constants (Lan–DeMets O'Brien–Fleming K = 4: 4.333, 2.963, 2.359, 2.014; the
classical O'Brien–Fleming and Pocock constants of Jennison & Turnbull's Table 2.1: 2.024 and 2.361 at K = 4).

The boundaries are for a z statistic with known variance. Seeds are few here (5 to 40), so the repeated
confidence interval at look k is ``mean_k +- crit_k s_k / sqrt n_k`` with a t critical value: ``c_k`` converted to
a t quantile with ``n_k - 1`` degrees of freedom at the same tail probability, then multiplied by one factor
``gamma`` calibrated by simulation so that the intervals of all looks hold *jointly* at 95 % for normal
differences (the statistics ``T_k`` are pivotal there, so the calibration is exact up to its Monte Carlo error;
without it the joint coverage is about 0.944 to 0.948). A pair stops at the first look whose interval decides
its verdict (:func:`sparq_replay.stats.intervals.judge`); because every interval holds at once with 95 %, so do
the verdicts, whichever look each is read at. Heavy tails break the normal model (a rare collapse of a run):
:func:`collapses` flags them, and the anytime design (``sequential``) holds there.

No maintained Python package does this (``gsdesign`` on PyPI holds three integration helpers, no spending or
boundaries; R's ``gsDesign`` and ``ldbounds`` do), so it is written here, in numpy and scipy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import optimize
from scipy.stats import norm
from scipy.stats import t as student_t

from sparq_replay.errors import SparqError
from sparq_replay.stats.intervals import Interval

SPENDINGS = ("obf", "pocock")
#: Points of the integration grid on each look's continuation region (odd, for Simpson's rule).
GRID = 1201
#: Simulated studies that calibrate the t-converted critical values (their Monte Carlo error on the joint
#: coverage is about 0.0005).
CALIBRATION_STUDIES = 200_000


class DesignError(SparqError):
    """A design that cannot be built (looks not increasing, too few seeds at the first look, a bad spending)."""


def spent(kind: str, t: np.ndarray | float, alpha: float = 0.05) -> np.ndarray:
    """The two-sided alpha spent by information fraction ``t`` (Lan–DeMets): 'obf' (each side spends
    ``2 - 2 Phi(z_{alpha/4} / sqrt t)``, so both together ``alpha`` at t = 1) or 'pocock'."""
    t = np.asarray(t, dtype=float)
    if kind == "obf":
        side = norm.isf(alpha / 4) / np.sqrt(np.maximum(t, 1e-300))
        return np.where(t > 0, 2.0 * (2.0 - 2.0 * norm.cdf(side)), 0.0)
    if kind == "pocock":
        return alpha * np.log(1.0 + (math.e - 1.0) * t)
    raise DesignError(f"spending must be one of {', '.join(SPENDINGS)}, got {kind!r}")


def _simpson_weights(n: int, width: float) -> np.ndarray:
    w = np.ones(n)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return w * width / (3.0 * (n - 1))


def _pdf(x: np.ndarray) -> np.ndarray:
    """The standard normal density, as ``norm.pdf`` computes it without its argument checks (ten times faster on
    the look-to-look kernel, which the boundaries' root-finding evaluates a hundred times)."""
    out = np.square(x)
    out *= -0.5
    np.exp(out, out=out)
    out *= 1.0 / math.sqrt(2.0 * math.pi)
    return out


class _Integrator:
    """The sub-density of S_k on the continuation region, carried look to look (Armitage–McPherson–Rowe)."""

    def __init__(self, fractions: Sequence[float]) -> None:
        self.t = np.asarray(fractions, dtype=float)
        self.grid: np.ndarray | None = None
        self.density: np.ndarray | None = None
        self.weights: np.ndarray | None = None

    def crossing(self, k: int, c: float) -> float:
        """P(|Z_k| >= c and no crossing before k), given the boundaries fixed for looks before k."""
        b = c * math.sqrt(self.t[k])
        if k == 0:
            return float(2.0 * norm.sf(c))
        d = math.sqrt(self.t[k] - self.t[k - 1])
        s, g, w = self.grid, self.density, self.weights
        out = norm.cdf((-b - s) / d) + norm.sf((b - s) / d)
        return float(np.sum(w * g * out))

    def fix(self, k: int, c: float) -> None:
        """Fix look k's boundary and carry the sub-density to its continuation region."""
        b = c * math.sqrt(self.t[k])
        new = np.linspace(-b, b, GRID)
        if k == 0:
            dens = norm.pdf(new / math.sqrt(self.t[0])) / math.sqrt(self.t[0])
        else:
            d = math.sqrt(self.t[k] - self.t[k - 1])
            kernel = _pdf((new[:, None] - self.grid[None, :]) / d) / d
            dens = kernel @ (self.weights * self.density)
        self.grid, self.density, self.weights = new, dens, _simpson_weights(GRID, 2 * b)


def spending_boundaries(fractions: Sequence[float], kind: str = "obf", alpha: float = 0.05) -> np.ndarray:
    """Two-sided z boundaries c_1..c_K of a Lan–DeMets spending design at information ``fractions`` (ending
    at 1)."""
    t = np.asarray(fractions, dtype=float)
    cum = spent(kind, t, alpha)
    steps = np.diff(np.concatenate([[0.0], cum]))
    integ = _Integrator(t)
    out = []
    for k, target in enumerate(steps):
        if k == 0:
            c = float(norm.isf(target / 2)) if target > 0 else 40.0
        elif target <= 1e-15:
            c = 40.0
        else:
            c = optimize.brentq(lambda x, k=k, target=target: integ.crossing(k, x) - target, 0.1, 40.0, xtol=1e-10)
        integ.fix(k, c)
        out.append(c)
    return np.asarray(out)


def constant_boundaries(fractions: Sequence[float], kind: str = "obf", alpha: float = 0.05) -> np.ndarray:
    """The classical designs: O'Brien–Fleming ``c_k = C / sqrt(t_k)`` or Pocock ``c_k = C``, with C such that
    the total crossing probability is ``alpha`` (Jennison & Turnbull 2000, Table 2.1)."""
    t = np.asarray(fractions, dtype=float)
    shape = 1.0 / np.sqrt(t) if kind == "obf" else np.ones_like(t)
    if kind not in SPENDINGS:
        raise DesignError(f"kind must be one of {', '.join(SPENDINGS)}, got {kind!r}")

    def total(c: float) -> float:
        integ = _Integrator(t)
        p = 0.0
        for k, ck in enumerate(c * shape):
            p += integ.crossing(k, ck)
            if k < len(t) - 1:  # the last look's continuation region is never used
                integ.fix(k, ck)
        return p - alpha

    constant = optimize.brentq(total, 1.0, 6.0, xtol=1e-10)
    return constant * shape


def _t_converted(z: np.ndarray, looks: Sequence[int]) -> np.ndarray:
    """Each z boundary as the t quantile with n_k - 1 degrees of freedom at the same two-sided tail."""
    return student_t.isf(norm.sf(z), np.asarray(looks) - 1)


def _max_ratio(looks: Sequence[int], crit: np.ndarray, studies: int, seed: int, chunk: int = 50_000) -> np.ndarray:
    """max_k |T_k| / crit_k of ``studies`` simulated normal studies (T_k: the t statistic at look k)."""
    rng = np.random.default_rng(seed)
    idx = np.asarray(looks) - 1
    out = []
    for start in range(0, studies, chunk):
        mean, sd = running_mean_sd(rng.standard_normal((min(chunk, studies - start), looks[-1])))
        tstat = mean[:, idx] / (sd[:, idx] / np.sqrt(idx + 1))
        out.append(np.max(np.abs(tstat) / crit, axis=1))
    return np.concatenate(out)


@lru_cache(maxsize=64)
def _calibration(looks: tuple[int, ...], kind: str, alpha: float) -> tuple[tuple[float, ...], float]:
    z = spending_boundaries([n / looks[-1] for n in looks], kind, alpha)
    crit = _t_converted(z, looks)
    ratio = _max_ratio(looks, crit, CALIBRATION_STUDIES, seed=20_240_531)
    return tuple(float(v) for v in z), float(np.quantile(ratio, 1 - alpha))


@dataclass(frozen=True)
class GroupDesign:
    """Planned looks (seed counts), a spending type, the z boundaries and the calibrated t critical values."""

    looks: tuple[int, ...]
    spending: str = "obf"
    alpha: float = 0.05

    def __post_init__(self) -> None:
        if not self.looks or any(b <= a for a, b in zip(self.looks, self.looks[1:], strict=False)):
            raise DesignError(f"looks must be increasing seed counts, got {list(self.looks)}")
        if self.looks[0] < 3:
            raise DesignError(f"the first look needs at least 3 seeds (a spread to scale by), got {self.looks[0]}")
        if self.spending not in SPENDINGS:
            raise DesignError(f"`spending` must be one of {', '.join(SPENDINGS)}, got {self.spending!r}")
        if not 0 < self.alpha < 0.5:
            raise DesignError(f"alpha must be in (0, 0.5), got {self.alpha}")

    @property
    def z(self) -> np.ndarray:
        return np.asarray(_calibration(self.looks, self.spending, self.alpha)[0])

    @property
    def gamma(self) -> float:
        """The calibration factor on the t-converted critical values (>= 1 where the plain conversion
        under-covers)."""
        return _calibration(self.looks, self.spending, self.alpha)[1]

    @property
    def critical(self) -> np.ndarray:
        """The t critical value of each look's repeated confidence interval."""
        return _t_converted(self.z, self.looks) * self.gamma

    def look_index(self, n: int) -> int:
        """The index of the look at ``n`` seeds; a count between looks is refused (intervals hold only there)."""
        if n not in self.looks:
            raise DesignError(f"{n} seeds is not a planned look ({list(self.looks)})")
        return self.looks.index(n)

    def interval(self, diffs: Sequence[float]) -> Interval:
        """The repeated confidence interval at the look of ``len(diffs)`` seeds."""
        x = np.asarray(diffs, dtype=float)
        crit = self.critical[self.look_index(len(x))]
        mean = float(x.mean())
        half = crit * float(x.std(ddof=1)) / math.sqrt(len(x))
        return Interval(mean, mean - half, mean + half, len(x), "group-sequential repeated")


def decided(low: np.ndarray, high: np.ndarray, margin: float) -> np.ndarray:
    """Vectorised: whether an interval decides a verdict of :func:`~sparq_replay.stats.intervals.judge`
    (excludes zero, or lies inside the margin)."""
    return (low > 0) | (high < 0) | ((low > -margin) & (high < margin))


@dataclass(frozen=True)
class Operating:
    """What a design does with differences of one distribution, simulated: the share of studies decided, the
    mean seeds spent, and the joint coverage of its intervals (all looks reached)."""

    decided: float
    mean_seeds: float
    coverage: float
    studies: int


def running_mean_sd(draw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised over studies [studies, n]: the mean and sample sd after each of the first n values (sd 0 for
    one value)."""
    n = np.arange(1, draw.shape[1] + 1)
    csum, csq = np.cumsum(draw, axis=1), np.cumsum(draw * draw, axis=1)
    mean = csum / n
    return mean, np.sqrt(np.maximum((csq - n * mean**2) / np.maximum(n - 1, 1), 0))


def simulate(design: GroupDesign, draw: np.ndarray, margin: float, true_mean: float) -> Operating:
    """The design run on simulated studies ``draw`` [studies, looks[-1]] of paired differences: each stops at
    its first deciding look; coverage counts studies whose intervals hold ``true_mean`` at every look."""
    looks = np.asarray(design.looks)
    mean, sd = running_mean_sd(np.asarray(draw, dtype=float)[:, : looks[-1]])
    mean, sd = mean[:, looks - 1], sd[:, looks - 1]
    half = design.critical * sd / np.sqrt(looks)
    low, high = mean - half, mean + half
    dec = decided(low, high, margin)
    first = np.where(dec.any(axis=1), dec.argmax(axis=1), len(looks) - 1)
    covered = np.all((low <= true_mean) & (true_mean <= high), axis=1)
    return Operating(float(dec.any(axis=1).mean()), float(looks[first].mean()), float(covered.mean()), len(draw))


def fixed_operating(n: int, draw: np.ndarray, margin: float, true_mean: float, alpha: float = 0.05) -> Operating:
    """A fixed design of ``n`` seeds with the t interval, on the same simulated studies."""
    x = draw[:, :n]
    mean, sd = x.mean(axis=1), x.std(axis=1, ddof=1)
    half = student_t.isf(alpha / 2, n - 1) * sd / math.sqrt(n)
    low, high = mean - half, mean + half
    return Operating(float(decided(low, high, margin).mean()), float(n),
                     float(((low <= true_mean) & (true_mean <= high)).mean()), len(draw))


def collapses(diffs: Sequence[float], threshold: float = 5.0) -> list[int]:
    """Indices of differences beyond ``threshold`` robust standard deviations (1.4826 MAD) from the median:
    a run that collapsed, a tail the normal model's calibration does not cover."""
    x = np.asarray(diffs, dtype=float)
    if len(x) < 5:
        return []
    mad = 1.4826 * float(np.median(np.abs(x - np.median(x))))
    if mad == 0:
        return []
    return [int(i) for i in np.flatnonzero(np.abs(x - np.median(x)) > threshold * mad)]
