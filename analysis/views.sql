-- Views over every run under a runs folder. `{runs}` is replaced by the folder's path before execution
-- (e.g. by sparq_replay.db, or by hand: sed 's|{runs}|runs|g' analysis/views.sql | duckdb).
CREATE OR REPLACE VIEW steps    AS SELECT * FROM read_parquet('{runs}/*/steps/*.parquet',    union_by_name = true);
CREATE OR REPLACE VIEW episodes AS SELECT * FROM read_parquet('{runs}/*/episodes/*.parquet', union_by_name = true);
CREATE OR REPLACE VIEW evals    AS SELECT * FROM read_parquet('{runs}/*/evals/*.parquet',    union_by_name = true);
