"""The query-policy wing: one Protocol (``base.QueryPolicy``), one typed per-step context
(``base.StepContext``), one registry (``registry``: names and a user's ``module:Class``), used by collect and the
replay alike. ``policies`` the paper's four, ``gate`` the shared budget and cooldown, ``progress`` SPARQ's
progress proxies, ``offline`` the policies that read the log (uncertainty, hindsight), ``interventions`` the
explainer's placement arms, ``tuning`` a policy set at a budget. A new query policy goes here.
"""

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
