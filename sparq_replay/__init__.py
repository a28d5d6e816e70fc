"""sparq-replay: dense human-in-the-loop RL logs for the SPARQ cube-picking task, replayable under any query policy.

The public surface, what a user may import from ``sparq_replay`` (everything else may move between releases):

* a query policy of one's own: :class:`QueryPolicy` (the Protocol), :class:`StepContext` (what it sees each
  step), :class:`Decision`, :data:`REGISTRY` (the names ``--policy`` knows) and :func:`resolve` /
  :func:`make_policy` (a name or ``module:Class`` to a policy);
* the log: :func:`open_run` (a run folder, checksums verified), :func:`list_runs`, the Parquet schemas
  :data:`STEPS`, :data:`EPISODES`, :data:`EVALS` and :data:`SCHEMA_VERSION`;
* :func:`connect`: a DuckDB connection with every view over ``runs/`` and ``results/`` registered, and
  :func:`read_sql` (a shipped query of ``analysis/``, by name);
* the paper's table and charts from online runs, as the notebooks use them: :func:`choose_cohort` (the runs of one
  campaign, else :class:`CohortError`), :func:`online_runs`, :func:`summarise_online`, :data:`PUBLISHED` (the
  paper's Table 1), :func:`learning_curves_chart`, :func:`query_usage_chart`;
* a task of one's own: :class:`Task` (the Protocol a task implements), :class:`TaskEnv` (what its env offers),
  :class:`PickCubeEnv` (the cube's env, to build on), :func:`resolve_task` (a name or ``module:Class`` to a
  task, else :class:`TaskError`), :func:`tasks` (the ones a campaign can name) and :func:`make_env` (a task's env
  from an env table);
* the configuration: :class:`CampaignConfig` and its parts (:class:`EnvConfig`, :class:`OracleConfig`,
  :class:`LearnerConfig`, :class:`QueryConfig`, :class:`EvalConfig`, :class:`LogConfig`), :func:`load_campaign`.

The names load lazily (PEP 562), so ``import sparq_replay`` stays cheap: torch, PyBullet and DuckDB load only when
a name that needs them is first used. Importing it pins MKL's and ATen's code paths for this process and its
workers (``sparq_replay.numerics``: the same seed, the same run on any x86-64 machine) and registers the
task with gymnasium as :data:`ENV_ID` (``gymnasium.make("sparq_replay/CubePick-v0", campaign="quick")``;
``env={...}`` overrides the env table).
"""

from __future__ import annotations

import importlib
from typing import Any

from sparq_replay import numerics

# First, before anything here can start torch: MKL's and ATen's code paths pinned, so that a seed gives the same
# run on any x86-64 machine (docs/reproducibility.md); workers inherit the environment.
numerics.pin()

__version__ = "0.5.0"

#: Each public name and the module that defines it.
_HOMES: dict[str, str] = {
    "QueryPolicy": "sparq_replay.querying.base", "StepContext": "sparq_replay.querying.base",
    "Decision": "sparq_replay.querying.base", "ProgressStats": "sparq_replay.querying.base",
    "LearnerDiagnostics": "sparq_replay.querying.base",
    "REGISTRY": "sparq_replay.querying.registry", "resolve": "sparq_replay.querying.registry",
    "make_policy": "sparq_replay.querying.registry", "PolicyLoadError": "sparq_replay.querying.registry",
    "open_run": "sparq_replay.log.reader", "list_runs": "sparq_replay.log.reader", "RunLog": "sparq_replay.log.reader",
    "LogError": "sparq_replay.log.reader",
    "STEPS": "sparq_replay.log.schema", "EPISODES": "sparq_replay.log.schema", "EVALS": "sparq_replay.log.schema",
    "SCHEMA_VERSION": "sparq_replay.log.schema",
    "connect": "sparq_replay.db", "read_sql": "sparq_replay.db",
    "choose_cohort": "sparq_replay.report.cohorts", "CohortError": "sparq_replay.report.cohorts",
    "online_runs": "sparq_replay.report.paper", "summarise_online": "sparq_replay.report.paper",
    "PUBLISHED": "sparq_replay.report.paper", "learning_curves_chart": "sparq_replay.report.charts",
    "query_usage_chart": "sparq_replay.report.charts",
    "CampaignConfig": "sparq_replay.config", "EnvConfig": "sparq_replay.config", "OracleConfig": "sparq_replay.config",
    "LearnerConfig": "sparq_replay.config", "QueryConfig": "sparq_replay.config", "EvalConfig": "sparq_replay.config",
    "LogConfig": "sparq_replay.config", "ConfigError": "sparq_replay.config", "load_campaign": "sparq_replay.config",
    "Task": "sparq_replay.sim.tasks", "TaskEnv": "sparq_replay.sim.tasks", "resolve_task": "sparq_replay.sim.tasks",
    "tasks": "sparq_replay.sim.tasks", "make_env": "sparq_replay.sim.tasks", "TaskError": "sparq_replay.sim.tasks",
    "PickCubeEnv": "sparq_replay.sim.env",
}

#: The tasks' gymnasium id (``sparq_replay.sim.tasks.make_task_env`` builds it; the env table's ``task`` picks one).
ENV_ID = "sparq_replay/CubePick-v0"

__all__ = ["ENV_ID", "__version__", *_HOMES]


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="sparq_replay.sim.tasks:make_task_env")


_register()


def __getattr__(name: str) -> Any:
    """Load a public name from its home module on first use."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'sparq_replay' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
