"""The log's schema, as code: one pyarrow schema per table, and the schema version.

Seed, run, episode and step are columns, never parsed out of file names. Units: positions and distances in
metres (``*_x``, ``*_y``, ``*dist``), actions and observations normalised to [-1, 1], times in seconds.
``docs/schema.md`` documents every column; ``tests/test_log.py`` checks that it names them all.
"""

from __future__ import annotations

import pyarrow as pa

SCHEMA_VERSION = 2
"""2 added the full pre-attempt state to ``steps`` (``cube_yaw``, ``aim_x``, ``aim_y``)."""
READABLE_VERSIONS = (1, 2)
"""Versions this code reads: a version-1 ``steps`` file gets the version-2 columns as nulls."""

_f64, _f32, _i64, _i32, _b, _s = pa.float64(), pa.float32(), pa.int64(), pa.int32(), pa.bool_(), pa.string()


def _branch(prefix: str) -> list[pa.Field]:
    """The columns of one branch's transition (``learner`` or ``oracle``)."""
    return [
        pa.field(f"{prefix}_ax", _f32), pa.field(f"{prefix}_ay", _f32),
        pa.field(f"{prefix}_reward", _f64), pa.field(f"{prefix}_success", _b),
        pa.field(f"{prefix}_dist", _f64), pa.field(f"{prefix}_terminated", _b),
        pa.field(f"{prefix}_truncated", _b),
        pa.field(f"{prefix}_next_obs_x", _f32), pa.field(f"{prefix}_next_obs_y", _f32),
    ]


STEPS = pa.schema([
    pa.field("run_id", _s), pa.field("policy", _s), pa.field("seed", _i64),
    pa.field("step", _i64), pa.field("episode", _i64), pa.field("t", _i32),
    pa.field("obs_x", _f32), pa.field("obs_y", _f32),
    pa.field("cube_x", _f64), pa.field("cube_y", _f64),
    pa.field("cube_yaw", _f64), pa.field("aim_x", _f64), pa.field("aim_y", _f64),
    pa.field("proposal_source", _s),
    *_branch("learner"),
    pa.field("oracle_abstained", _b),
    *_branch("oracle"),
    pa.field("queried", _b), pa.field("executed", _s), pa.field("gate_reason", _s),
    pa.field("f", _f64), pa.field("reward_eff", _f64), pa.field("reward_shadow", _f64),
    pa.field("budget_remaining", _i64), pa.field("cooldown", _i32),
    pa.field("progress_j", _f64), pa.field("progress_delta_j", _f64), pa.field("progress_best_j", _f64),
    pa.field("steps_since_improvement", _i64),
    pa.field("q_min", _f64), pa.field("q_gap", _f64), pa.field("log_prob", _f64), pa.field("ent_coef", _f64),
    pa.field("wall_time", _f64),
], metadata={"sparq_replay.schema_version": str(SCHEMA_VERSION), "sparq_replay.table": "steps"})

EPISODES = pa.schema([
    pa.field("run_id", _s), pa.field("policy", _s), pa.field("seed", _i64), pa.field("episode", _i64),
    pa.field("start_step", _i64), pa.field("length", _i32), pa.field("success", _b),
    pa.field("return_env", _f64), pa.field("return_eff", _f64), pa.field("queries", _i32),
    pa.field("final_dist", _f64), pa.field("cube_x", _f64), pa.field("cube_y", _f64),
], metadata={"sparq_replay.schema_version": str(SCHEMA_VERSION), "sparq_replay.table": "episodes"})

EVALS = pa.schema([
    pa.field("run_id", _s), pa.field("policy", _s), pa.field("seed", _i64), pa.field("step", _i64),
    pa.field("episodes", _i32), pa.field("success_rate", _f64), pa.field("first_attempt_success", _f64),
    pa.field("mean_attempts", _f64), pa.field("mean_return", _f64),
    pa.field("final_dist_median", _f64), pa.field("final_dist_mad", _f64),
], metadata={"sparq_replay.schema_version": str(SCHEMA_VERSION), "sparq_replay.table": "evals"})

TABLES: dict[str, pa.Schema] = {"steps": STEPS, "episodes": EPISODES, "evals": EVALS}

ADDED_IN_2 = {"steps": ("cube_yaw", "aim_x", "aim_y")}
"""Columns that version 2 added, per table."""


def version_1(table: str) -> pa.Schema:
    """The schema a version-1 file of ``table`` has."""
    schema = TABLES[table]
    for name in ADDED_IN_2.get(table, ()):
        schema = schema.remove(schema.get_field_index(name))
    return schema
