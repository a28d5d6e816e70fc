"""The explainer's summary sentences, each built from verdicts of the one rule (:func:`sparq_replay.stats.intervals.judge`,
``docs/explain.md``, "Verdicts"): the placement headroom, the plateau of label efficiency, Random's parity.

A sentence never contradicts its numbers: it says "better" only when the interval of the difference lies above
zero, "worse" only when it lies below, "no difference that matters" only when it lies inside (-MARGIN, +MARGIN),
and otherwise says the seeds do not decide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sparq_replay.stats.intervals import MARGIN, Verdict, judge

#: The label-efficiency curve has reached its plateau when the last grid step's rise is shown to be below this.
PLATEAU_RISE = 0.05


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
        nums = self.rise.numbers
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
