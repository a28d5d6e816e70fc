"""The log: schema round-trip, the documented schema, DuckDB over a real run, manifest, compaction."""

from __future__ import annotations

import json
import re
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sparq_replay.log.manifest import Manifest, ManifestError
from sparq_replay.log.reader import LogError, open_run
from sparq_replay.log.schema import SCHEMA_VERSION, TABLES
from sparq_replay.log.writer import RunWriter

from .conftest import rows_of

ROOT = Path(__file__).resolve().parents[1]


def test_schema_round_trip(tmp_path, tiny_run):
    run = open_run(tiny_run)
    for name, schema in TABLES.items():
        table = run.read(name)
        assert table.schema.equals(schema, check_metadata=False)
        pq.write_table(table, tmp_path / f"{name}.parquet")
        again = pq.read_table(tmp_path / f"{name}.parquet")
        assert again.schema.equals(table.schema) and rows_of(again) == rows_of(table)


def test_docs_name_every_column():
    doc = (ROOT / "docs" / "schema.md").read_text()
    documented = set(re.findall(r"^\| `([a-z_0-9]+)` \|", doc, flags=re.M))
    for name, schema in TABLES.items():
        missing = set(schema.names) - documented
        assert not missing, f"docs/schema.md lacks {name} columns {sorted(missing)}"


def test_docs_name_every_column_of_the_results_tables():
    """The frontier, curves and queries schemas, and every column a summary (with a validation's bias) holds."""
    import pyarrow as pa

    from sparq_replay.replay.frontier import SUMMARY_METRICS, TRUST_METRICS, summarise
    from sparq_replay.replay.schema import CURVES, FRONTIER, QUERIES
    from sparq_replay.validate.bias import BIAS_COLUMNS

    doc = (ROOT / "docs" / "schema.md").read_text()
    results = doc[doc.index("# The results tables"):]
    named = set(re.findall(r"`([a-z_0-9]+)`", results))
    for name, schema in (("frontier", FRONTIER), ("curves", CURVES), ("queries", QUERIES)):
        missing = set(schema.names) - named
        assert not missing, f"docs/schema.md's results tables lack {name} columns {sorted(missing)}"
    row = {f.name: ("x" if f.type == "string" else True if f.type == "bool" else 1) for f in FRONTIER}
    made = summarise(pa.Table.from_pylist([row], schema=FRONTIER), "chain").schema.names  # what a summary holds
    summary = {c for c in made if not c.endswith(("_ci_low", "_ci_high"))} | set(BIAS_COLUMNS) - {
        "validated_bias_ci_low", "validated_bias_ci_high"}
    assert {*SUMMARY_METRICS, *TRUST_METRICS} <= set(made)
    assert not summary - named, f"docs/schema.md lacks summary columns {sorted(summary - named)}"
    assert "`<metric>_ci_low`" in results and "`<metric>_ci_high`" in results


def test_tiny_run_is_complete_and_consistent(tiny_run):
    m = Manifest.load(tiny_run)
    assert m.status == "complete" and m.steps_done == 240 and m.rows["steps"] == 240
    assert m.schema_version == SCHEMA_VERSION and m.packages["pybullet"] != "not installed"
    assert m.config["learner"]["query_cost"] == 0.05
    con = duckdb.connect()
    steps = f"'{tiny_run}/steps/*.parquet'"
    n, lo, hi, distinct = con.execute(f"SELECT count(*), min(step), max(step), count(DISTINCT step) FROM {steps}").fetchone()
    assert (n, lo, hi, distinct) == (240, 0, 239, 240)
    queried = con.execute(f"SELECT count(*) FILTER (WHERE queried) FROM {steps}").fetchone()[0]
    assert queried == m.budget == 72  # 30 % of 240: p = 0.5 spends it all
    # Both branches are present at every step where the oracle answered.
    missing = con.execute(f"SELECT count(*) FROM {steps} WHERE learner_reward IS NULL OR isnan(learner_reward) "
                          f"OR oracle_reward IS NULL OR isnan(oracle_reward)").fetchone()[0]
    assert missing == 0
    # The executed branch is the oracle's exactly on queried steps.
    bad = con.execute(f"SELECT count(*) FROM {steps} WHERE queried <> (executed = 'oracle')").fetchone()[0]
    assert bad == 0
    episodes = con.execute(f"SELECT sum(length) FROM '{tiny_run}/episodes/*.parquet'").fetchone()[0]
    assert episodes <= 240
    evals = con.execute(f"SELECT list(step ORDER BY step) FROM '{tiny_run}/evals/*.parquet'").fetchone()[0]
    assert evals == [120, 240]


def test_compacted_files_have_large_row_groups(tiny_run):
    files = list((tiny_run / "steps").glob("*.parquet"))
    assert [f.name for f in files] == ["part-0000.parquet"]
    assert pq.ParquetFile(files[0]).metadata.num_row_groups == 1


def test_writer_chunks_truncate_and_compact(tmp_path):
    w = RunWriter(tmp_path)
    schema = TABLES["evals"]
    row = {n: (0 if pa.types.is_integer(schema.field(n).type) else 0.0) for n in schema.names}
    row.update(run_id="r", policy="p")
    for first in (0, 10, 20):
        w.add("evals", {**row, "step": first})
        w.flush(first)
    assert w.rows_written["evals"] == 3
    w.truncate_from(10)
    assert w.rows_written["evals"] == 1
    w.add("evals", {**row, "step": 10})
    w.flush(10)
    w.compact()
    table = pq.read_table(tmp_path / "evals" / "part-0000.parquet")
    assert table.column("step").to_pylist() == [0, 10]


def test_other_schema_version_is_refused(tmp_path, tiny_run):
    data = json.loads((tiny_run / "manifest.json").read_text())
    data["schema_version"] = SCHEMA_VERSION + 1
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ManifestError, match="schema version"):
        Manifest.load(tmp_path)
    with pytest.raises(LogError, match="schema version"):
        open_run(tmp_path)


def test_corrupt_manifest_is_refused(tmp_path):
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(LogError, match="corrupt manifest"):
        open_run(tmp_path)


def test_writer_refuses_a_row_that_does_not_match_its_schema(tmp_path, tiny_run):
    """A misspelt or missing key is an error at the writer, not a silent null column."""
    row = open_run(tiny_run).read("episodes").to_pylist()[0]
    writer = RunWriter(tmp_path / "r")
    writer.add("episodes", row)
    with pytest.raises(ValueError, match=r"unknown \['retrun_env'\], missing \['return_env'\]"):
        writer.add("episodes", {**{k: v for k, v in row.items() if k != "return_env"}, "retrun_env": 1.0})
    with pytest.raises(ValueError, match=r"missing \['cube_y'\]"):
        writer.add("episodes", {k: v for k, v in row.items() if k != "cube_y"})
    assert writer.pending("episodes") == 1
