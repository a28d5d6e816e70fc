"""Where a Table 1 or a frontier chart's numbers come from, declared once: replay cells, or online runs whose
success intervals are anytime-valid (seeds added while looking) or each cell's own (a fixed design's)."""

from __future__ import annotations

from enum import StrEnum

from sparq_replay.stats.designs import Design


class Source(StrEnum):
    """``replay`` (a frontier's cells), ``online`` (a sequential online frontier's runs: anytime-valid success
    intervals) or ``online-fixed`` (a fixed design's runs, or a group design's at its planned looks)."""

    REPLAY = "replay"
    ONLINE = "online"
    ONLINE_FIXED = "online-fixed"

    @classmethod
    def of_design(cls, design: Design) -> Source:
        """The source of an online frontier's cells under ``design``."""
        return cls.ONLINE if design.seeds_added_while_looking else cls.ONLINE_FIXED

    @property
    def online(self) -> bool:
        return self is not Source.REPLAY

    @property
    def success_interval(self) -> str:
        """How a chart names the success band."""
        return {Source.REPLAY: "95 % Wilson interval over seeds",
                Source.ONLINE: "anytime-valid 95 % CI over seeds",
                Source.ONLINE_FIXED: "95 % Wilson interval of each cell over its seeds"}[self]
