"""The search space of ``tune``: which query settings a candidate may change, and how far.

A space is written as comma-separated ``name=spec`` items over the fields of ``QueryConfig`` (every policy, a
user's own ``module:Class`` included, takes its settings from it; the budget is ``tune --budget``'s, never
searched)::

    patience=2:30            an integer range (the field is an int), both ends included
    worsen_eps=0:0.2         a float range
    window=2:50:log          a range searched on a log scale (both ends > 0)
    progress=return|dist     a choice among values
    cooldown=3               one value: set for every candidate, not searched

Every value a candidate could take is checked against the campaign's own rules (e.g. patience >= 1) before any
cell runs, so a space that would fail at its 30th candidate fails at once, in one line.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from sparq_replay.config import CampaignConfig, ConfigError, QueryConfig
from sparq_replay.errors import SparqError
from sparq_replay.querying.tuning import with_settings

#: Fields of QueryConfig a space may not name: the budget is the study's, one for every candidate.
NOT_TUNABLE = ("budget_pct",)


class SpaceError(SparqError):
    """A search space that cannot be read or names a setting no candidate may take."""


class ParamKind(StrEnum):
    """How a searched setting varies: over an integer or a real range, among choices, or not at all (fixed)."""

    INT = "int"
    FLOAT = "float"
    CHOICE = "choice"
    FIXED = "fixed"

    @property
    def ranged(self) -> bool:
        return self in (ParamKind.INT, ParamKind.FLOAT)


@dataclass(frozen=True)
class Param:
    """One searched (or fixed) query setting."""

    name: str
    kind: ParamKind
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()

    def describe(self) -> str:
        if self.kind.ranged:
            return f"{self.name}={self.low:g}:{self.high:g}{':log' if self.log else ''}"
        return f"{self.name}={'|'.join(str(c) for c in self.choices)}"


def tunable_fields() -> dict[str, type]:
    """The query settings a space may name, with their types."""
    types = {"int": int, "float": float, "str": str}
    return {f.name: types[str(f.type)] for f in dataclasses.fields(QueryConfig) if f.name not in NOT_TUNABLE}


def _value(name: str, typ: type, text: str) -> Any:
    try:
        return typ(text) if typ is not int else int(text, 10)
    except ValueError:
        raise SpaceError(f"`space` {name}: {text!r} is not {'an integer' if typ is int else 'a number'}") from None


def _param(item: str, fields: dict[str, type]) -> Param:
    name, eq, spec = (part.strip() for part in item.partition("="))
    if not eq or not name or not spec:
        raise SpaceError(f"`space`: {item.strip()!r} is not name=low:high, name=a|b or name=value")
    if name not in fields:
        raise SpaceError(f"`space`: {name!r} is not a tunable query setting (known: {', '.join(fields)})")
    typ = fields[name]
    if ":" in spec:
        if typ is str:
            raise SpaceError(f"`space` {name}: a text setting takes choices (a|b), not a range")
        parts = spec.split(":")
        log = len(parts) == 3 and parts[2].strip() == "log"
        if len(parts) not in (2, 3) or (len(parts) == 3 and not log):
            raise SpaceError(f"`space` {name}: a range is low:high or low:high:log, got {spec!r}")
        low, high = (_value(name, typ, p.strip()) for p in parts[:2])
        if not low < high:
            raise SpaceError(f"`space` {name}: low must be below high, got {spec!r}")
        if log and low <= 0:
            raise SpaceError(f"`space` {name}: a log range needs low > 0, got {spec!r}")
        return Param(name, ParamKind.INT if typ is int else ParamKind.FLOAT, float(low), float(high), log)
    values = tuple(_value(name, typ, v.strip()) for v in spec.split("|"))
    if len(set(values)) != len(values):
        raise SpaceError(f"`space` {name}: a choice is listed twice in {spec!r}")
    return Param(name, ParamKind.FIXED if len(values) == 1 else ParamKind.CHOICE, choices=values)


def parse_space(text: str, base: CampaignConfig) -> tuple[Param, ...]:
    """The space written in ``text`` (module docstring), every value it allows checked against ``base``'s rules;
    :class:`SpaceError` in one line otherwise."""
    items = [i for i in text.split(",") if i.strip()]
    if not items:
        raise SpaceError("`space` is empty: name at least one setting, e.g. 'patience=2:30'")
    fields = tunable_fields()
    params = [_param(i, fields) for i in items]
    names = [p.name for p in params]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpaceError(f"`space` names {', '.join(twice)} twice")
    for p in params:
        for value in (p.low, p.high) if p.kind.ranged else p.choices:
            value = int(value) if p.kind is ParamKind.INT else value
            try:
                dataclasses.replace(base, query=with_settings(base.query, {p.name: value})).validate()
            except ConfigError as err:
                raise SpaceError(f"`space` {p.name}={value}: {err}") from None
    if all(p.kind is ParamKind.FIXED for p in params):
        raise SpaceError("`space` fixes every setting it names: give at least one a range or choices to search")
    return tuple(params)


def settings_of(params: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    """A candidate's settings in the stable order ``CellSpec.query`` keeps (sorted by name)."""
    return tuple(sorted(params.items()))
