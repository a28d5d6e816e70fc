"""Query policies: one Protocol, one typed per-step context, one registry (used by collect and replay alike)."""

from sparq_replay.querying.base import (
    Decision,
    LearnerDiagnostics,
    ProgressStats,
    QueryPolicy,
    StepContext,
)
from sparq_replay.querying.gate import QueryGate
from sparq_replay.querying.registry import REGISTRY, PolicyLoadError, make_policy

__all__ = [
    "REGISTRY",
    "Decision",
    "LearnerDiagnostics",
    "PolicyLoadError",
    "ProgressStats",
    "QueryGate",
    "QueryPolicy",
    "StepContext",
    "make_policy",
]
