"""The explainer's verdicts, each derived from intervals by one written rule (``docs/explain.md``, "Verdicts").

A verdict never contradicts its numbers: a sentence says "better" only when the interval of the difference lies
above zero, "worse" only when it lies below, "no difference that matters" only when it lies inside
(-MARGIN, +MARGIN), and otherwise says the seeds do not decide. The thresholds are stated once, here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: A difference in held-out success smaller than this is one that would not change a user's choice of policy.
MARGIN = 0.1
#: The label-efficiency curve has reached its plateau when the last grid step's rise is shown to be below this.
PLATEAU_RISE = 0.05


@dataclass(frozen=True)
class Verdict:
    """A difference (policy minus baseline) judged from its 95 % interval."""

    kind: str
    """'better by more than the margin', 'better', 'worse by more than the margin', 'worse', 'equivalent'
    (inside the margin), 'undecided' (the interval spans zero and reaches past the margin), 'too few seeds'."""
    mean: float
    low: float
    high: float

    @property
    def significant(self) -> bool:
        """The interval excludes zero."""
        return self.kind.startswith(("better", "worse"))

    @property
    def numbers(self) -> str:
        """The mean and its interval, signed."""
        return (f"{self.mean:+.2f}" if math.isnan(self.low) else
                f"{self.mean:+.2f} [95 % CI {self.low:+.2f}, {self.high:+.2f}]")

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
        nums = self.numbers
        words = {
            "better by more than the margin": f"beats {baseline} by more than {MARGIN:g}",
            "better": f"beats {baseline} (by less than {MARGIN:g} or not shown to be more)",
            "worse by more than the margin": f"does worse than {baseline} by more than {MARGIN:g}",
            "worse": f"does significantly worse than {baseline}",
            "equivalent": f"is within {MARGIN:g} of {baseline}",
            "undecided": f"is not told apart from {baseline} by these seeds",
            "too few seeds": f"against {baseline}: too few seeds for an interval",
        }[self.kind]
        return f"{name} {words} ({nums})"


def judge(mean: float, low: float, high: float) -> Verdict:
    """The rule: a difference's 95 % interval [low, high] against zero and against +-:data:`MARGIN`.

    * low > 0: better; *by more than the margin* when also mean >= MARGIN (the interval excludes zero and the
      estimate clears the margin);
    * high < 0: worse; *by more than the margin* when also mean <= -MARGIN;
    * -MARGIN < low and high < MARGIN (and zero inside): equivalent;
    * otherwise undecided; a NaN interval (one seed): too few seeds.
    """
    if math.isnan(mean) or math.isnan(low) or math.isnan(high):
        return Verdict("too few seeds", mean, low, high)
    if low > 0:
        return Verdict("better by more than the margin" if mean >= MARGIN else "better", mean, low, high)
    if high < 0:
        return Verdict("worse by more than the margin" if mean <= -MARGIN else "worse", mean, low, high)
    if low > -MARGIN and high < MARGIN:
        return Verdict("equivalent", mean, low, high)
    return Verdict("undecided", mean, low, high)


def placement_verdict(headroom: Verdict, causal: dict[str, Verdict]) -> str:
    """The headroom finding's summary sentence from its verdicts (hindsight - random, each causal policy - random)."""
    better = [n for n, v in causal.items() if v.kind.startswith("better")]
    worse = [n for n, v in causal.items() if v.kind.startswith("worse")]
    parts = []
    if better:
        parts.append(f"{' and '.join(better)} beat{'s' if len(better) == 1 else ''} random")
    elif worse:
        parts.append(f"no causal policy beats random, and {' and '.join(worse)} do{'es' if len(worse) == 1 else ''} "
                     "significantly worse")
    elif all(v.kind == "equivalent" for v in causal.values()):
        parts.append(f"every causal policy is within {MARGIN:g} of random")
    else:
        parts.append("no causal policy is told apart from random by these seeds")
    if headroom.kind == "better by more than the margin":
        parts.append(f"a placement that knew the gains (hindsight, not achievable online) would gain more than "
                     f"{MARGIN:g}")
    elif headroom.kind == "equivalent":
        parts.append(f"even hindsight placement is within {MARGIN:g} of random")
    elif headroom.kind.startswith("worse"):
        parts.append("hindsight placement does worse than random (it is no ceiling)")
    else:
        parts.append("hindsight's headroom over random is not resolved by these seeds")
    sentence = "; ".join(parts)
    if all(v.kind == "equivalent" for v in [headroom, *causal.values()]):
        sentence += ": where the queries go hardly matters here"
    return sentence[0].upper() + sentence[1:] + "."


@dataclass(frozen=True)
class Plateau:
    """Whether the label-efficiency curve has stopped rising at the largest n asked."""

    reached: bool
    rise: Verdict
    """The paired (by seed) rise from the last-but-one to the last grid point."""

    def text(self, n_last: int) -> str:
        r = self.rise
        nums = f"{r.mean:+.2f}" if math.isnan(r.low) else f"{r.mean:+.2f} [95 % CI {r.low:+.2f}, {r.high:+.2f}]"
        if self.reached:
            return f"the curve has flattened by n = {n_last} (last grid step's rise {nums}, shown below {PLATEAU_RISE:g})"
        return (f"the curve is not shown to have flattened by n = {n_last} (last grid step's rise {nums}; a plateau "
                f"needs it shown below {PLATEAU_RISE:g}): success at the largest n is a lower bound, not a plateau")


def plateau(mean: float, low: float, high: float) -> Plateau:
    """The rule: the plateau is reached when the upper end of the last grid step's rise interval is below
    :data:`PLATEAU_RISE` (a NaN interval, one seed, never shows it)."""
    v = judge(mean, low, high)
    return Plateau(not math.isnan(high) and high < PLATEAU_RISE, v)


def parity_broken(causal: dict[str, Verdict]) -> list[str]:
    """The causal policies that break Random's parity: better by more than the margin, interval above zero."""
    return [n for n, v in causal.items() if v.kind == "better by more than the margin"]
