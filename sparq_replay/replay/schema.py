"""The results tables' schemas, as code (the log's are in :mod:`sparq_replay.log.schema`)."""

from __future__ import annotations

import pyarrow as pa

_f, _i, _s, _b = pa.float64(), pa.int64(), pa.string(), pa.bool_()
_key = [pa.field("policy", _s), pa.field("budget_pct", _f), pa.field("seed", _i)]

FRONTIER = pa.schema([
    *_key, pa.field("causal", _b), pa.field("log_run_id", _s), pa.field("steps", _i), pa.field("episodes", _i),
    pa.field("success_rate", _f), pa.field("first_attempt_success", _f), pa.field("final_dist_median", _f),
    pa.field("final_dist_mad", _f), pa.field("queries_used", _i), pa.field("budget_queries", _i),
    pa.field("budget_pct_steps", _f), pa.field("budget_pct_episode", _f), pa.field("cost_adj_return", _f),
    pa.field("queries_per_success", _f), pa.field("stream_successes", _i), pa.field("query_cost", _f),
    pa.field("sparq_cooldown", _i), pa.field("action_gap", _f), pa.field("wall_time", _f),
    # a chain cell's (null elsewhere): its trust figure (replay.chain.Trust), and on a relabelled log where its
    # labels came from (replay.chain_teacher)
    pa.field("model_attempts", _i), pa.field("boundary_share", _f), pa.field("unsure_share", _f),
    pa.field("labels_from_person", _i), pa.field("labels_from_teacher_model", _i),
])

QUERIES = pa.schema([*_key, pa.field("step", _i), pa.field("reason", _s)])

CURVES = pa.schema([
    *_key, pa.field("step", _i), pa.field("episodes", _i), pa.field("success_rate", _f),
    pa.field("first_attempt_success", _f), pa.field("mean_attempts", _f), pa.field("mean_return", _f),
    pa.field("final_dist_median", _f), pa.field("final_dist_mad", _f),
])

RESULT_TABLES = {"frontier": FRONTIER, "queries": QUERIES, "curves": CURVES}
