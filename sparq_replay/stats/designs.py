"""The online frontier's designs, declared once: how each chooses its seeds, which interval it reads a pair by,
how its tables name that interval, and whether its cost can be forecast.

* ``group``: planned looks, alpha spending, repeated intervals that hold at every look at once (the default);
* ``fixed``: ``max_seeds`` a cell chosen before any run, one round, the fixed-n t interval (valid because n was not
  chosen by looking);
* ``anytime``: seeds in rounds, anytime-valid intervals (confidence sequences on [-1, 1]).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the intervals load scipy: a command line that only names a design does not need them
    from sparq_replay.stats.group_sequential import GroupDesign
    from sparq_replay.stats.intervals import Interval


class Design(StrEnum):
    """An online frontier's design (module docstring)."""

    GROUP = "group"
    FIXED = "fixed"
    ANYTIME = "anytime"

    @classmethod
    def read(cls, text: str) -> Design:
        """A design as a table or record names it; 'sequential' is the anytime design's name before 0.1."""
        return cls.ANYTIME if text == "sequential" else cls(text)

    @property
    def interval_words(self) -> str:
        """How a table names the design's interval."""
        return {Design.GROUP: "group-sequential repeated", Design.FIXED: "fixed-n t",
                Design.ANYTIME: "anytime-valid"}[self]

    @property
    def round_word(self) -> str:
        """What one batch of runs is called: a planned look, or a round of seeds."""
        return "look" if self is Design.GROUP else "round"

    @property
    def seeds_added_while_looking(self) -> bool:
        """Seeds were added while looking, so a cell's own success interval must be anytime-valid too."""
        return self is Design.ANYTIME

    @property
    def forecastable(self) -> bool:
        """The planner forecasts its runs (the anytime design's stopping has no closed form here)."""
        return self is not Design.ANYTIME

    @property
    def has_planned_looks(self) -> bool:
        """It takes ``looks`` (and an alpha spending) of its own."""
        return self is Design.GROUP

    def planned_looks(self, first_seeds: int, round_seeds: int, max_seeds: int,
                      looks: tuple[int, ...]) -> tuple[int, ...]:
        """The seed counts a pair is judged at: the group design's looks (``looks``, or four equal ones), the fixed
        design's one, the anytime design's rounds."""
        if self is Design.FIXED:
            return (max_seeds,)
        if self is Design.ANYTIME:
            return tuple(sorted({*range(first_seeds, max_seeds, round_seeds), max_seeds}))
        return looks or default_looks(max_seeds)

    def interval(self, diffs: Sequence[float], group: GroupDesign | None = None) -> Interval:
        """The design's 95 % interval of paired differences at a look (``group``: the group design's looks)."""
        from sparq_replay.stats.intervals import t_interval
        from sparq_replay.stats.sequential import anytime_interval

        if self is Design.GROUP:
            if group is None:
                raise ValueError("the group design reads its repeated interval from its looks: pass them")
            return group.interval(diffs)
        if self is Design.FIXED:
            return t_interval(diffs)
        return anytime_interval(diffs, lo=-1.0, hi=1.0)


def default_looks(max_seeds: int, k: int = 4) -> tuple[int, ...]:
    """``k`` looks evenly up to ``max_seeds`` (fewer where seeds are few: every look at least 3 seeds, no two
    alike): 20 -> 5, 10, 15, 20; 40 -> 10, 20, 30, 40."""
    return tuple(sorted({max(3, round(max_seeds * (i + 1) / k)) for i in range(k)}))
