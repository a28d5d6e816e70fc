"""A pair's verdict in the online frontier: a policy against random at one budget, judged on the paired
difference of the outcome over the seeds of its look. Frozen; a dict only at the Parquet boundary
(:meth:`PairVerdict.to_row`), where ``verdicts.parquet`` keeps the columns it always had."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sparq_replay.rows import Row
from sparq_replay.stats.designs import Design
from sparq_replay.stats.outcomes import Outcome

#: The verdicts that leave a pair open (more seeds may decide it).
UNDECIDED = ("undecided", "too few seeds")


@dataclass(frozen=True)
class ReplayScreen:
    """The replay's own verdict on a pair (a replay frontier of the same log, paired by seed); ``screened``: it
    called the policy worse than random, so the pair keeps its first seeds."""

    replay_diff: float
    replay_verdict: str
    replay_seeds: int
    screened: bool


@dataclass(frozen=True)
class PairVerdict:
    """A policy against random at one budget: the paired difference (``diff``, with the design's 95 % interval
    ``diff_low``–``diff_high`` and the spread ``diff_sd``) over ``seeds`` seeds, and the verdict on it.
    ``exploratory_*``: for an anytime pair that reached its last seed, what a fixed-n t interval says of the
    same runs (labelled exploratory: a reading chosen after looking). ``screen``: the replay's verdict, when the
    frontier had a screen; ``rounds``: the rounds run when it was read."""

    policy: str
    budget_pct: float
    baseline: str
    seeds: int
    runs: int
    diff: float
    diff_low: float
    diff_high: float
    diff_sd: float
    verdict: str
    decided: bool
    design: Design
    outcome: Outcome
    collapses: int
    exploratory_low: float
    exploratory_high: float
    exploratory_verdict: str
    screen: ReplayScreen | None = None
    rounds: int = 0

    @property
    def pair(self) -> tuple[str, float]:
        return self.policy, self.budget_pct

    @property
    def screened(self) -> bool:
        """Held at its first seeds by the replay's screen."""
        return self.screen is not None and self.screen.screened

    @property
    def open(self) -> bool:
        """Still to be looked at again: undecided and not screened."""
        return not self.decided and not self.screened

    @property
    def has_spread(self) -> bool:
        """Whether its seeds give a spread (two or more)."""
        return not math.isnan(self.diff_sd)

    def label(self) -> str:
        return f"{self.policy} @ {self.budget_pct:g} %"

    def to_row(self) -> Row:
        """The row of ``verdicts.parquet``: the judged columns, the screen's (when there was one), the rounds."""
        row = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("screen", "rounds")}
        row["design"], row["outcome"] = self.design.value, self.outcome.value
        if self.screen is not None:
            row.update(dataclasses.asdict(self.screen))
        row["rounds"] = self.rounds
        return row
