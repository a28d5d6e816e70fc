"""Shared by the benchmarks: print the cumulative time of named functions from a cProfile run."""

from __future__ import annotations

import pstats
from collections.abc import Iterable
from pathlib import Path


def print_hotspots(stats: pstats.Stats, names: Iterable[str], title: str) -> None:
    """One line per function name: its largest cumulative time and the file it lives in."""
    print(f"\n{title} (cumulative s, profiled):")
    for name in names:
        hits = [(v[3], k) for k, v in stats.stats.items() if k[2] == name]  # type: ignore[attr-defined]
        if hits:
            total, key = max(hits)
            print(f"  {name:12s} {total:7.2f}  ({Path(key[0]).name})")
