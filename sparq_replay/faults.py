"""Fail points for the fault-injection harness (``benchmarks/fault_injection.py``, ``tests/test_faults.py``).

``point(name)`` kills this process with SIGKILL -- no cleanup, no flush, as a power cut would -- when the
environment variable ``SPARQ_REPLAY_FAILPOINT`` is ``name`` or ``name:N`` (the N-th time the point is reached).
Unset, it is one dictionary lookup. The points sit where a crash is hardest to survive: between the two renames of
a compaction or a checkpoint swap, inside a manifest write, between a cell's files, between a tuning study's rung
reported and judged.
"""

from __future__ import annotations

import os
import signal
from collections import Counter

ENV = "SPARQ_REPLAY_FAILPOINT"
_reached: Counter[str] = Counter()


def point(name: str) -> None:
    """SIGKILL this process here if the fail point ``name`` is armed."""
    armed = os.environ.get(ENV)
    if not armed:
        return
    target, _, nth = armed.partition(":")
    if target != name:
        return
    _reached[name] += 1
    if _reached[name] >= int(nth or 1):
        os.kill(os.getpid(), signal.SIGKILL)
