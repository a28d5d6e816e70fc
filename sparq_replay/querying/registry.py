"""The one registry of query policies: the CLI's choices come from it; ``module:Class`` loads a user's own."""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable

import numpy as np

from sparq_replay.config import QueryConfig
from sparq_replay.errors import SparqError
from sparq_replay.querying.base import NeedsLog, QueryPolicy
from sparq_replay.querying.interventions import INTERVENTIONS
from sparq_replay.querying.offline import Hindsight, Uncertainty
from sparq_replay.querying.policies import Always, NoOracle, RandomQuery, Sparq

REGISTRY: dict[str, Callable[[QueryConfig], QueryPolicy]] = {
    "no_oracle": NoOracle,
    "random": RandomQuery,
    "always": Always,
    "sparq": Sparq,
    "uncertainty": Uncertainty,
    "hindsight": Hindsight,
}


class PolicyLoadError(SparqError):
    """A policy name is unknown, or a ``module:Class`` does not load or does not implement the Protocol."""


def resolve(name: str) -> Callable[[QueryConfig], QueryPolicy]:
    """The factory for a registered name or a ``module:Class`` path."""
    if name in REGISTRY:
        return REGISTRY[name]
    if name in INTERVENTIONS:
        return INTERVENTIONS[name]
    if ":" not in name:
        raise PolicyLoadError(f"unknown query policy {name!r} (known: {', '.join(REGISTRY)}; the explainer's "
                              f"interventions: {', '.join(INTERVENTIONS)}; or module:Class)")
    module_name, _, attr = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:  # any import failure is the user's module failing to load
        raise PolicyLoadError(f"cannot import {module_name!r} for policy {name!r}: {err}") from err
    cls = getattr(module, attr, None)
    if cls is None:
        raise PolicyLoadError(f"module {module_name!r} has no {attr!r}")
    if not inspect.isclass(cls) or not all(callable(getattr(cls, m, None)) for m in ("reset", "decide")):
        raise PolicyLoadError(f"{name!r} does not implement the QueryPolicy protocol (reset(rng), decide(ctx))")
    return cls


def is_causal(name: str) -> bool:
    """Whether a policy decides from the past only (``causal = False`` marks a policy that needs the whole log)."""
    return bool(getattr(resolve(name), "causal", True))


def require_online(name: str) -> None:
    """A policy that can run in ``collect``: it resolves and it is causal; else :class:`PolicyLoadError`."""
    if not is_causal(name):
        raise PolicyLoadError(f"policy {name!r} needs the whole log (it is not causal): use it with frontier")


def make_policy(name: str, config: QueryConfig) -> QueryPolicy:
    """Build a fresh policy object; every run gets its own."""
    factory = resolve(name)
    try:
        policy = factory(config)
    except TypeError as err:
        raise PolicyLoadError(f"policy {name!r} must take a QueryConfig: {err}") from err
    if not isinstance(policy, QueryPolicy):
        raise PolicyLoadError(f"{name!r} does not implement the QueryPolicy protocol")
    return policy


def reads_diagnostics(policy: QueryPolicy) -> bool:
    """Whether a policy reads the learner's diagnostics (``reads_diagnostics = False`` says it never does; a
    policy that does not say is assumed to read them). The replay skips the learner call for those that don't."""
    return bool(getattr(policy, "reads_diagnostics", True))


def reads_progress(name: str) -> bool:
    """Whether a policy's decisions read the progress statistics (``reads_progress = False`` says they never
    do; a policy that does not say is assumed to). For the others the replay's ``own-actions`` mode equals
    ``own``, so ``validate`` runs it only for these."""
    return bool(getattr(resolve(name), "reads_progress", True))


def prepare(policy: QueryPolicy, gain: np.ndarray, budget_queries: int) -> None:
    """Hand a non-causal policy the whole log's per-step gain before the walk (the :class:`NeedsLog` protocol);
    a causal policy gets nothing."""
    if isinstance(policy, NeedsLog):
        policy.prepare(gain, budget_queries)
