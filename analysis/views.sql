-- The views over every run and every frontier result at once. sparq_replay.db.connect() runs this file with
-- {runs} and {results} replaced by the folders' paths; a view whose files do not exist (yet) is created
-- empty with the schema of code instead. Views read the Parquet lazily: nothing is loaded into memory.

-- One row per run manifest.
CREATE OR REPLACE VIEW runs AS
SELECT run_id, policy, seed, status, steps_done, steps_target, budget, schema_version, created, updated,
       config, packages, rows
FROM read_json_auto('{runs}/*/manifest.json', union_by_name = true, format = 'auto');

CREATE OR REPLACE VIEW steps    AS SELECT * FROM read_parquet('{runs}/*/steps/*.parquet',    union_by_name = true);
CREATE OR REPLACE VIEW episodes AS SELECT * FROM read_parquet('{runs}/*/episodes/*.parquet', union_by_name = true);
CREATE OR REPLACE VIEW evals    AS SELECT * FROM read_parquet('{runs}/*/evals/*.parquet',    union_by_name = true);

-- Frontier results: each results folder's assembled tables (summary: per policy and budget, mean and CI over
-- seeds; read from the folders that hold a frontier, not a validation's summary), with the folder's name as
-- `frontier_id`.
CREATE OR REPLACE VIEW frontier AS
SELECT * EXCLUDE (filename), regexp_extract(filename, '([^/]+)/frontier\.parquet$', 1) AS frontier_id
FROM read_parquet('{results}/*/frontier.parquet', union_by_name = true, filename = true);
CREATE OR REPLACE VIEW summary AS
SELECT * EXCLUDE (filename), regexp_extract(filename, '([^/]+)/summary\.parquet$', 1) AS frontier_id
FROM read_parquet({frontier_summaries}, union_by_name = true, filename = true);
CREATE OR REPLACE VIEW queries AS
SELECT * EXCLUDE (filename), regexp_extract(filename, '([^/]+)/queries\.parquet$', 1) AS frontier_id
FROM read_parquet('{results}/*/queries.parquet', union_by_name = true, filename = true);
CREATE OR REPLACE VIEW curves AS
SELECT * EXCLUDE (filename), regexp_extract(filename, '([^/]+)/curves\.parquet$', 1) AS frontier_id
FROM read_parquet('{results}/*/curves.parquet', union_by_name = true, filename = true);
