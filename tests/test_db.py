"""DuckDB over everything: the views against the files they read, `sql`, `table`, `plots`, the notebooks."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.db import connect
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.schema import TABLES
from sparq_replay.log.writer import RunWriter
from sparq_replay.report.paper import online_runs, summarise_online

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture(scope="module")
def runs_root(tiny_run, tiny_no_oracle_run, tmp_path_factory):
    """Both tiny runs side by side in one runs folder."""
    root = tmp_path_factory.mktemp("allruns")
    for run in (tiny_run, tiny_no_oracle_run):
        shutil.copytree(run, root / run.name)
    return root


def test_views_match_the_files(runs_root, tiny_frontier):
    results, _ = tiny_frontier
    con = connect(runs_root, results)
    for view in ("steps", "episodes", "evals"):
        files = sorted(str(p) for p in runs_root.glob(f"*/{view}/*.parquet"))
        expected = sum(pq.ParquetFile(f).metadata.num_rows for f in files)
        assert con.execute(f"SELECT count(*) FROM {view}").fetchone()[0] == expected
        assert set(TABLES[view].names) <= {d[0] for d in con.execute(f"SELECT * FROM {view} LIMIT 0").description}
    assert con.execute("SELECT count(*), count(DISTINCT run_id) FROM steps").fetchone() == (480, 2)
    runs = con.execute("SELECT run_id, status, steps_done FROM runs ORDER BY run_id").fetchall()
    assert runs == [("tiny-no_oracle-s0", "complete", 240), ("tiny-random-s0", "complete", 240)]
    cells = pq.read_table(results / "frontier-tiny" / "frontier.parquet").num_rows
    assert con.execute("SELECT count(*), min(frontier_id) FROM frontier").fetchone() == (cells, "frontier-tiny")
    queries = pq.read_table(results / "frontier-tiny" / "queries.parquet").num_rows
    assert con.execute("SELECT count(*) FROM queries").fetchone()[0] == queries
    assert con.execute("SELECT count(*) FROM curves").fetchone()[0] == cells


def test_views_exist_when_nothing_was_written(tmp_path):
    con = connect(tmp_path / "no_runs", tmp_path / "no_results")
    for view in ("runs", "steps", "episodes", "evals", "frontier", "queries", "curves"):
        assert con.execute(f"SELECT count(*) FROM {view}").fetchone()[0] == 0


def test_sql_command_formats_and_errors(runs_root, tmp_path):
    base = ["sql", "--runs", str(runs_root), "--results", str(tmp_path / "none")]
    q = "SELECT policy, count(*) AS n FROM steps GROUP BY policy ORDER BY policy"
    result = runner.invoke(app, [*base, q], env={"COLUMNS": "200"})
    assert result.exit_code == 0 and "no_oracle" in result.output and "240" in result.output
    result = runner.invoke(app, [*base, q, "--format", "csv"])
    assert result.exit_code == 0 and result.output.splitlines() == ['"policy","n"', '"no_oracle",240', '"random",240']
    result = runner.invoke(app, [*base, q, "--format", "json"])
    assert json.loads(result.output) == [{"policy": "no_oracle", "n": 240}, {"policy": "random", "n": 240}]
    out = tmp_path / "q.parquet"
    assert runner.invoke(app, [*base, q, "--format", "parquet", "--output", str(out)]).exit_code == 0
    assert pq.read_table(out).to_pylist() == [{"policy": "no_oracle", "n": 240}, {"policy": "random", "n": 240}]
    again = runner.invoke(app, [*base, q, "--format", "parquet", "--output", str(out)])
    assert again.exit_code == 2 and "exists" in again.output
    nested = runner.invoke(app, [*base, "SELECT [1, 2] AS xs, {'a': 1} AS s", "--format", "csv"])
    assert nested.exit_code == 0 and nested.output.splitlines()[1] == '"[1, 2]","{""a"": 1}"'
    bad = runner.invoke(app, [*base, "SELEC nothing FROM steps"])
    assert bad.exit_code == 2 and bad.output.startswith("error: Parser Error") and len(bad.output.strip().splitlines()) == 1
    assert runner.invoke(app, [*base, q, "--format", "xml"]).exit_code == 2
    assert runner.invoke(app, [*base, q, "--format", "parquet"]).exit_code == 2


def _known_run(root: Path, run_id: str, policy: str, seed: int, success_rate: float) -> None:
    """A synthetic complete run with hand-made rows, so Table 1's numbers are known in advance (a fake log:
    the point is arithmetic over known counts, which a real run cannot give)."""
    from sparq_replay.config import CampaignConfig, to_dict

    run_dir = root / run_id
    w = RunWriter(run_dir)
    for step in range(10):  # 4 episodes: lengths 1, 2, 3, 4; each ends in success; queries at steps 0 and 5
        episode, t = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2), (3, 3)][step]
        success = step in (0, 2, 5, 9)
        row = {n: None for n in TABLES["steps"].names}
        row.update(run_id=run_id, policy=policy, seed=seed, step=step, episode=episode, t=t, queried=step in (0, 5),
                   executed="oracle" if step in (0, 5) else "learner", learner_reward=0.5, oracle_reward=1.5,
                   learner_success=success and step not in (0, 5), oracle_success=success, oracle_abstained=False)
        w.add("steps", row)
    w.add("evals", {**{n: 0 for n in TABLES["evals"].names}, "run_id": run_id, "policy": policy, "seed": seed,
                    "step": 10, "success_rate": success_rate, "final_dist_median": 0.002, "final_dist_mad": 0.001})
    w.flush(0)
    m = Manifest(run_id=run_id, policy=policy, seed=seed, steps_target=10, config=to_dict(CampaignConfig()),
                 status="complete", steps_done=10)
    m.save(run_dir)


def test_table_on_known_counts(tmp_path):
    _known_run(tmp_path, "k-random-s0", "random", 0, 0.8)
    _known_run(tmp_path, "k-random-s1", "random", 1, 1.0)
    rows = online_runs(connect(tmp_path, tmp_path / "none"))
    r = rows[0]
    # 10 steps, 4 episodes, 2 queries, 4 successes; executed rewards: 2 x 1.5 + 8 x 0.5 = 7.0
    assert (r["steps"], r["episodes"], r["queries"], r["successes"]) == (10, 4, 2, 4)
    assert r["total_reward"] == pytest.approx(7.0)
    assert r["budget_pct_steps"] == pytest.approx(20.0)
    assert r["budget_pct_episode"] == pytest.approx(100 * (2 / 4) / 5)
    assert r["cost_adj_return"] == pytest.approx(100 * (7.0 - 0.05 * 2) / 4)
    assert r["queries_per_success"] == pytest.approx(0.5)
    s = summarise_online(rows).to_pylist()[0]
    assert s["seeds"] == 2 and s["success_rate"] == pytest.approx(0.9)
    assert 0.0 <= s["success_rate_ci_low"] < 0.8 and 0.99 < s["success_rate_ci_high"] <= 1.0  # 2 seeds: wide
    assert s["ci_method"] == "wilson over seeds"
    result = runner.invoke(app, ["table", "--runs", str(tmp_path)], env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    assert "0.900" in result.output and "12.6%" in result.output and "10.0%" in result.output


def test_table_refuses_to_pool_runs_of_two_campaigns(tmp_path):
    """Runs of two settings in one folder (here the default campaign at 5,000 steps and a 3,000-step one): the
    table would average them as seeds; it refuses in one line and pools one campaign when told which."""
    from sparq_replay.config import CampaignConfig, to_dict

    _known_run(tmp_path, "k-random-s0", "random", 0, 0.8)
    _known_run(tmp_path, "k-random-s1", "random", 1, 1.0)
    other = tmp_path / "q-random-s2"
    shutil.copytree(tmp_path / "k-random-s0", other)
    m = json.loads((other / "manifest.json").read_text())
    m.update(run_id="q-random-s2", seed=2, config=to_dict(CampaignConfig(name="quick", steps=3000)))
    (other / "manifest.json").write_text(json.dumps(m))
    result = runner.invoke(app, ["table", "--runs", str(tmp_path)])
    assert result.exit_code == 2 and "2 different settings" in result.output and "--campaign" in result.output
    result = runner.invoke(app, ["table", "--runs", str(tmp_path), "--campaign", "default"], env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    assert "default (5000 steps" in result.output and "2 runs" in result.output and "0.900" in result.output
    assert runner.invoke(app, ["table", "--runs", str(tmp_path), "--campaign", "nope"]).exit_code == 2


@pytest.mark.slow  # about 20 s; test_cli's empty and wrong folders keep the one-line errors in the default suite
def test_commands_that_find_nothing_say_so(tmp_path, tiny_frontier):
    from .conftest import console_script, script_env

    (tmp_path / "empty").mkdir()
    (tmp_path / "README.md").write_text("# not a run\n")
    for args, fragment in ((["check", "README.md"], "nothing was checked"),
                           (["check", str(tmp_path / "empty")], "nothing was checked"),
                           (["sql", "SELECT count(*) FROM steps", "--runs", str(tmp_path / "a"), "--results",
                             str(tmp_path / "b")], "no runs in"),
                           (["table", "--runs", str(tmp_path / "empty")], "no complete online runs"),
                           (["plots", "--runs", str(tmp_path / "empty")], "no complete online runs")):
        done = subprocess.run([*console_script(), *args], capture_output=True, text=True, env=script_env(),
                              cwd=tmp_path if args[0] == "check" and args[1] == "README.md" else None)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and fragment in lines[0], (args, done.stderr)
    results, _ = tiny_frontier
    con = connect(tmp_path / "none", results)
    n = con.execute("SELECT count(*) FROM summary WHERE frontier_id = 'frontier-tiny'").fetchone()[0]
    assert n == len(pq.read_table(results / "frontier-tiny" / "summary.parquet"))


def test_table_through_a_pipe_holds_every_number_and_every_format_parses(tmp_path):
    """``sparq-replay table > file``: stdout is not a terminal; no cell is cut to fit 80 columns."""
    import csv
    import io
    import json
    import subprocess

    from .conftest import console_script, script_env

    _known_run(tmp_path, "k-random-s0", "random", 0, 0.8)
    _known_run(tmp_path, "k-random-s1", "random", 1, 1.0)
    run = lambda *extra: subprocess.run([*console_script(), "table", "--runs", str(tmp_path), *extra],  # noqa: E731
                                        capture_output=True, text=True, env=script_env(), timeout=120)
    piped = run()  # the one that needs a real pipe: the console script's stdout is not a terminal
    assert piped.returncode == 0 and "…" not in piped.stdout
    assert "0.900 [" in piped.stdout and "12.6%" in piped.stdout and "Queries / Success" in piped.stdout
    # The machine formats in this process (CliRunner's stdout is not a terminal either; no start-up to pay again).
    here = lambda *extra: runner.invoke(app, ["table", "--runs", str(tmp_path), *extra])  # noqa: E731
    md = here("--format", "markdown").stdout
    assert "| Method | Success Rate |" in md and "| 0.900 [" in md.replace("random | ", "| ")
    rows = list(csv.DictReader(io.StringIO(here("--format", "csv").stdout)))
    assert float(rows[0]["success_rate"]) == pytest.approx(0.9) and float(rows[0]["paper_success_rate"]) == 1.0
    records = json.loads(here("--format", "json").stdout)
    assert records[0]["policy"] == "random" and records[0]["seeds"] == 2
    bad = run("--format", "xml")
    assert bad.returncode == 2 and bad.stderr.startswith("error: Invalid value for '--format'")
    assert len(bad.stderr.splitlines()) == 1


def test_table_from_frontier_and_plots(tiny_frontier, runs_root, tmp_path):
    results, _ = tiny_frontier
    result = runner.invoke(app, ["table", "--from-frontier", str(results / "frontier-tiny")], env={"COLUMNS": "250"})
    assert result.exit_code == 0 and "hindsight @ 20 % of steps (not online)" in result.output
    assert "Replay cells" in result.output and "(every seed)" not in result.output  # one seed: nothing to say
    narrow = runner.invoke(app, ["table", "--frontier", str(results / "frontier-tiny")], env={"COLUMNS": "100"})
    assert narrow.exit_code == 0 and "…" not in narrow.output and "paper" not in narrow.output.split("\n")[1]
    assert runner.invoke(app, ["table", "--from-frontier", str(tmp_path)]).exit_code == 2
    result = runner.invoke(app, ["plots", "--runs", str(runs_root), "--out", str(tmp_path / "figs")])
    assert result.exit_code == 0, result.output
    for name in ("figure2a", "figure2b"):
        html = (tmp_path / "figs" / f"{name}.html").read_text()
        assert "cdn.jsdelivr" not in html and (tmp_path / "figs" / f"{name}.png").stat().st_size > 1000
    assert runner.invoke(app, ["plots", "--runs", str(tmp_path / "none")]).exit_code == 2
    # With a frontier: each online policy's curve beside its replay cells' (random and no_oracle here)
    result = runner.invoke(app, ["plots", "--runs", str(runs_root), "--out", str(tmp_path / "figs2"),
                                 "--frontier", str(results / "frontier-tiny")])
    assert result.exit_code == 0, result.output
    html = (tmp_path / "figs2" / "figure2a-replay.html").read_text()
    assert '"replay 20.0%"' in html and '"online"' in html and "cdn.jsdelivr" not in html
    bad = runner.invoke(app, ["plots", "--runs", str(runs_root), "--frontier", str(tmp_path / "nowhere")])
    assert bad.exit_code == 2 and "no frontier results folder" in bad.output
    bad = runner.invoke(app, ["plots", "--runs", str(runs_root), "--out", str(tmp_path / "f3"), "--frontier", str(tmp_path)])
    assert bad.exit_code == 2 and "curves.parquet" in bad.output


@pytest.mark.parametrize("name", ["01_log_tour", "02_paper_table", "03_why_random"])
def test_notebooks_run_clean(name, runs_root, tiny_frontier, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    results, _ = tiny_frontier
    monkeypatch.setenv("SPARQ_RUNS", str(runs_root))
    monkeypatch.setenv("SPARQ_RESULTS", str(results))
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    private = [line for line in code.splitlines() if "from sparq_replay." in line or "import sparq_replay." in line]
    assert not private, f"{name} imports past the public surface: {private}"
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert sum(1 for c in nb.cells if c.cell_type == "markdown") >= 3  # prose between the queries


def test_many_runs_are_not_loaded_into_memory(runs_root):
    """The views are lazy: an aggregate over them runs without materialising the tables."""
    con = connect(runs_root)
    plan = " ".join(r[1] for r in con.execute("EXPLAIN SELECT count(*) FROM steps").fetchall())
    assert "READ_PARQUET" in plan.upper() or "PARQUET_SCAN" in plan.upper() or "TABLE_SCAN" in plan.upper()
    assert not math.isnan(con.execute("SELECT avg(learner_reward) FROM steps").fetchone()[0])
    assert duckdb.__version__ >= "2"


@pytest.mark.parametrize("name", ["01_log_tour", "02_paper_table", "03_why_random"])
def test_the_committed_notebooks_hold_the_outputs_of_one_clean_run(name):
    """Committed with what ``notebooks/execute.py`` wrote: every code cell run, top to bottom in one kernel, none
    failed (a notebook saved without outputs, or out of order, fails here)."""
    nb = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert [c["execution_count"] for c in code] == list(range(1, len(code) + 1))
    assert not [o for c in code for o in c["outputs"] if o["output_type"] == "error"]
    assert sum(1 for c in code if c["outputs"]) >= len(code) - 2  # the set-up cells may print nothing

