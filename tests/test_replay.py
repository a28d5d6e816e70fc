"""The replay engine: same data stream as online, causal policies under the cap, hindsight, resume, outputs."""

from __future__ import annotations

import dataclasses
import math
import textwrap

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.querying import REGISTRY
from sparq_replay.querying.tuning import sparq_cooldown_for
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.frontier import FrontierStore, run_frontier, summarise
from sparq_replay.replay.runner import LocalRunner
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.walk import run_cell, walk_cells
from sparq_replay.stats.intervals import mean_ci, pareto_mask

from .conftest import rows_of

FAST = {"curve_points": 1, "eval_episodes": 3}


def test_replaying_no_oracle_on_its_own_log_feeds_the_same_data_stream(tiny_no_oracle_run):
    """Online and replayed learner see the same transitions in the same order (the replay-of-itself check;
    final success at quick scale is compared in the slow test below)."""
    log = load_replay_log(tiny_no_oracle_run)
    _, learner = run_cell(CellSpec("no_oracle", 0.0, log.run.manifest.seed, str(tiny_no_oracle_run), **FAST), log,
                          learner="sb3")
    buf = learner.models[0].replay_buffer  # the SB3 reference learner: one SB3 SAC per member
    n = log.steps
    assert buf.pos == n
    np.testing.assert_array_equal(buf.observations[:n, 0], log.obs)
    np.testing.assert_array_equal(buf.actions[:n, 0], log.learner.action)
    np.testing.assert_array_equal(buf.next_observations[:n, 0], log.learner.next_obs)
    np.testing.assert_allclose(buf.rewards[:n, 0], log.learner.reward.astype(np.float32))
    np.testing.assert_array_equal(buf.dones[:n, 0].astype(bool), log.learner.terminated | log.learner.truncated)


def test_same_cell_same_result(tiny_no_oracle_run):
    spec = CellSpec("random", 20.0, 3, str(tiny_no_oracle_run), **FAST)
    a, _ = run_cell(spec)
    b, _ = run_cell(spec)
    drop = lambda row: {k: v for k, v in row.items() if k != "wall_time"}  # noqa: E731
    assert drop(a.row) == drop(b.row) and a.queries == b.queries and a.curve == b.curve


@pytest.fixture(scope="module")
def small_frontier(tiny_frontier, tiny_no_oracle_run):
    """Every registered policy at 5 % and 20 % of the tiny log, one seed (the session's frontier)."""
    _, store = tiny_frontier
    return store, store.load("frontier"), pq.read_table(store.folder / "summary.parquet"), load_replay_log(tiny_no_oracle_run)


def test_every_policy_stays_within_budget_in_replay(small_frontier):
    _, frontier, _, log = small_frontier
    rows = frontier.to_pylist()
    assert {r["policy"] for r in rows} == set(REGISTRY)
    for r in rows:
        assert r["queries_used"] <= r["budget_queries"] == math.floor(r["budget_pct"] / 100 * log.steps)
    always = {r["budget_pct"]: r["queries_used"] for r in rows if r["policy"] == "always"}
    assert always == {5.0: 12, 20.0: 48}


def test_always_takes_the_first_steps_and_hindsight_the_largest_gains(small_frontier):
    store, _, _, log = small_frontier
    q = pq.read_table(store.folder / "queries.parquet").to_pylist()
    steps = lambda pol, b: [r["step"] for r in q if r["policy"] == pol and r["budget_pct"] == b]  # noqa: E731
    assert steps("always", 5.0) == list(range(12))
    gain = log.gain()
    chosen = steps("hindsight", 20.0)
    assert len(chosen) == 48
    assert min(gain[chosen]) >= max(np.delete(gain, chosen))


def test_summary_and_pareto(small_frontier):
    _, _, summary, _ = small_frontier
    rows = summary.to_pylist()
    hindsight = [r for r in rows if r["policy"] == "hindsight"]
    assert hindsight and not any(r["causal"] or r["pareto"] for r in hindsight)
    assert any(r["pareto"] for r in rows)
    assert all(r["seeds"] == 1 and not r["ci_reliable"] for r in rows)


def test_interrupted_frontier_resumes_to_the_same_tables(small_frontier, tmp_path):
    store, frontier, _, log = small_frontier
    plan = dataclasses.replace(store.plan, policies=("random", "always"))

    class StopAfterOne(LocalRunner):
        def run(self, cells, on_done):
            on_done(cells[0], walk_cells([cells[0]])[0][0])
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_frontier(FrontierStore(tmp_path, plan, log), StopAfterOne(1))
    first = next(iter((tmp_path / "cells").glob("*.frontier.parquet")))
    stamp = first.stat().st_mtime_ns
    seen = []
    resumed, _ = run_frontier(FrontierStore(tmp_path, plan, log), LocalRunner(1),
                              lambda done, total, spec: seen.append(spec))
    assert first.stat().st_mtime_ns == stamp  # the finished cell was not recomputed
    assert len([s for s in seen if s is not None]) == len(plan.cells()) - 1
    key = lambda t: rows_of(t.drop_columns(["wall_time"]).sort_by([("policy", "ascending"), ("budget_pct", "ascending")]))  # noqa: E731
    expected = frontier.filter(np.isin(frontier.column("policy").to_numpy(zero_copy_only=False), ["random", "always"]))
    assert key(resumed) == key(expected)


def test_chart_html_is_self_contained(small_frontier):
    from sparq_replay.report.charts import frontier_chart, save_chart

    store, _, summary, _ = small_frontier
    paths = save_chart(frontier_chart(summary), store.folder / "chart")
    html = paths[0].read_text()
    assert "cdn.jsdelivr" not in html and "<script src=\"http" not in html
    assert "vega" in html and len(html) > 100_000  # the Vega runtime is inlined
    assert all(p.stat().st_size > 1000 for p in paths[1:])


def test_stats_known_answers():
    assert mean_ci([1.0, 1.0, 1.0]) == (1.0, 1.0, 1.0)
    mean, lo, hi = mean_ci([0.0, 1.0, 0.5, 0.25, 0.75])
    assert mean == 0.5 and 0.0 <= lo < 0.5 < hi <= 1.0
    assert math.isnan(mean_ci([0.3])[1])
    assert pareto_mask([0, 5, 10, 10], [0.2, 0.9, 0.8, 0.95]) == [True, True, False, True]
    assert sparq_cooldown_for(5) == 19 and sparq_cooldown_for(20) == 4 and sparq_cooldown_for(100) == 0


def test_summarise_groups_seeds():
    import pyarrow as pa

    from sparq_replay.replay.schema import FRONTIER

    base = {n: 0 for n in FRONTIER.names}
    rows = [{**base, "policy": "random", "budget_pct": 5.0, "seed": s, "causal": True, "log_run_id": "x",
             "success_rate": v, "budget_pct_steps": 5.0} for s, v in enumerate([0.5, 0.7, 0.9])]
    out = summarise(pa.Table.from_pylist(rows, schema=FRONTIER)).to_pylist()
    assert len(out) == 1 and out[0]["seeds"] == 3 and out[0]["success_rate"] == pytest.approx(0.7)


runner = CliRunner()

USER = '''
from sparq_replay.querying import Decision

class EveryTenth:
    def __init__(self, config):
        pass
    def reset(self, rng):
        pass
    def decide(self, ctx):
        return Decision(ctx.step % 10 == 0, "tenth")
'''


def test_frontier_cli_with_a_user_policy(tiny_no_oracle_run, tmp_path, monkeypatch):
    (tmp_path / "frontier_user_policy.py").write_text(textwrap.dedent(USER))
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "res"
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--budgets", "5",
                                 "--policy", "frontier_user_policy:EveryTenth", "--seeds", "1", "--out", str(out),
                                 "--jobs", "1", "--curve-points", "1", "--eval-episodes", "2", "--replay", "logged"],
                           env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    row = pq.read_table(out / "frontier.parquet").to_pylist()[0]
    assert row["policy"] == "frontier_user_policy:EveryTenth" and row["queries_used"] == 12
    assert (out / "frontier.html").exists() and "budget 5 %" in result.output


@pytest.mark.parametrize(("args", "fragment"), [
    (["--budgets", "5,x"], "--budgets"),
    (["--budgets", "0"], "outside (0, 100]"),
    (["--budgets", "150"], "outside (0, 100]"),
    (["--budgets", "5,5"], "duplicate"),
    (["--policy", "nope"], "unknown query policy"),
    (["--policy", "no_such_mod_q:Cls"], "cannot import"),
    (["--seeds", "0"], "--seeds"),
])
def test_frontier_bad_input(tiny_no_oracle_run, tmp_path, args, fragment):
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--out", str(tmp_path / "r"), *args])
    assert result.exit_code == 2, result.output
    assert fragment in result.output and "Traceback" not in result.output
    assert not (tmp_path / "r").exists()


def test_frontier_bad_logs(tiny_no_oracle_run, tmp_path):
    import json
    import shutil

    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(app, ["frontier", "--runs", str(empty)])
    assert result.exit_code == 2 and "no complete no_oracle run" in result.output
    result = runner.invoke(app, ["frontier", "--runs", str(tmp_path / "missing")])
    assert result.exit_code == 2 and "no runs folder" in result.output
    for change, fragment in [({"status": "interrupted"}, "not complete"), ({"schema_version": 99}, "schema version 99")]:
        bad = tmp_path / f"bad{len(fragment)}"
        shutil.copytree(tiny_no_oracle_run, bad)
        data = json.loads((bad / "manifest.json").read_text())
        data.update(change)
        (bad / "manifest.json").write_text(json.dumps(data))
        result = runner.invoke(app, ["frontier", "--log", str(bad), "--out", str(tmp_path / "o")])
        assert result.exit_code == 2 and fragment in result.output, result.output
    corrupt = tmp_path / "corrupt"
    shutil.copytree(tiny_no_oracle_run, corrupt)
    (corrupt / "steps" / "part-0000.parquet").write_bytes(b"not parquet")
    result = runner.invoke(app, ["frontier", "--log", str(corrupt), "--out", str(tmp_path / "o2")])
    assert result.exit_code == 2 and "corrupt" in result.output, result.output


@pytest.mark.slow
def test_replay_of_itself_lands_inside_the_run_to_run_spread(tmp_path):
    """Quick scale (about 8 minutes): replaying no_oracle on its own log with the run's seed ends inside the
    spread of independent online no_oracle runs (seeds 0-2), widened by a binomial margin for 50 cubes."""
    from sparq_replay.config import load_campaign
    from sparq_replay.log.reader import open_run
    from sparq_replay.online.collect import collect_run

    cfg = load_campaign(__import__("pathlib").Path(__file__).resolve().parents[1] / "collect" / "quick.toml")
    finals = []
    for seed in (0, 1, 2):
        m = collect_run(tmp_path, cfg, "no_oracle", seed)
        finals.append(open_run(tmp_path / m.run_id).read("evals").to_pylist()[-1]["success_rate"])
    res, _ = run_cell(CellSpec("no_oracle", 0.0, 0, str(tmp_path / "quick-no_oracle-s0"), curve_points=1))
    margin = 2 * math.sqrt(0.25 / 50)
    assert min(finals) - margin <= res.row["success_rate"] <= max(finals) + margin


def test_chunks_cover_every_cell_once_and_balance_the_cores(tiny_no_oracle_run):
    from sparq_replay.replay.runner import plan_chunks

    cells = [CellSpec("random", 5.0, s, str(tiny_no_oracle_run)) for s in range(70)]
    chunks = plan_chunks(cells, "batched", jobs=2, chunk=32)
    assert sorted((c for ch in chunks for c in ch), key=lambda c: c.seed) == cells
    assert len(chunks) % 2 == 0 and max(map(len, chunks)) <= 32 and max(map(len, chunks)) - min(map(len, chunks)) <= 1
    assert plan_chunks(cells[:3], "sb3", jobs=2, chunk=32) == [[c] for c in cells[:3]]
    assert len(plan_chunks(cells[:1], "batched", jobs=2, chunk=32)) == 1


def test_frontier_record_is_read_in_one_place(tmp_path):
    from sparq_replay.replay.frontier import FrontierError, read_record

    with pytest.raises(FrontierError, match="not a frontier results folder"):
        read_record(tmp_path)
    (tmp_path / "frontier.json").write_text("{not json")
    with pytest.raises(FrontierError, match="unreadable"):
        read_record(tmp_path)
    (tmp_path / "frontier.json").write_text('{"budgets": [5.0]}')
    assert read_record(tmp_path) == {"budgets": [5.0]}


def test_a_results_folder_has_one_writer(tiny_no_oracle_run, tmp_path):
    """While a frontier store is open on a folder, a frontier in another process on it exits 2 at once."""
    import subprocess

    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore

    from .conftest import console_script, script_env

    log = load_replay_log(tiny_no_oracle_run)
    folder = tmp_path / "f"
    plan = FrontierPlan(str(tiny_no_oracle_run), (5.0,), ("random",), (0,), curve_points=1, eval_episodes=1)
    FrontierStore(folder, plan, log)
    proc = subprocess.run([*console_script(), "frontier", "--log", str(tiny_no_oracle_run), "--out", str(folder),
                           "--budgets", "5", "--policy", "random", "--seeds", "1", "--curve-points", "1",
                           "--eval-episodes", "1"], capture_output=True, text=True, env=script_env(), timeout=120)
    assert proc.returncode == 2 and "another sparq-replay process" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not list((folder / "cells").iterdir())


def test_frontier_settings_sit_side_by_side_and_another_replay_mode_is_refused_with_its_command(
        tiny_no_oracle_run, tmp_path):
    """A folder of rate-tuned SPARQ cells asked again with ``--sparq-tuning fixed``: the cells of both settings sit
    side by side (a cell's id carries the setting) and the tables hold the last command's cells only. Another
    replay mode is refused before any cell, naming the mode the folder holds and the option that continues it;
    ``--force`` replaces the folder."""
    import json

    out = tmp_path / "res"
    base = ["frontier", "--log", str(tiny_no_oracle_run), "--budgets", "5", "--policy", "sparq", "--n-seeds", "1",
            "--out", str(out), "--jobs", "1", "--curve-points", "1", "--eval-episodes", "2", "--replay", "logged"]
    assert runner.invoke(app, base).exit_code == 0
    first = sorted(p.name for p in (out / "cells").iterdir())
    fixed = runner.invoke(app, [*base, "--sparq-tuning", "fixed"])
    assert fixed.exit_code == 0, fixed.output
    cells = sorted(p.name for p in (out / "cells").iterdir())
    assert set(first) < set(cells) and all("-tfixed" in c for c in set(cells) - set(first))
    assert json.loads((out / "frontier.json").read_text())["sparq_tuning"] == "fixed"
    assert pq.read_table(out / "frontier.parquet").num_rows == 1  # the fixed cell only
    chain = [*base[:-1], "chain", "--attempt-draws", "300"]
    refused = runner.invoke(app, chain)
    assert refused.exit_code == 2 and "holds a 'logged' replay" in refused.output
    assert "continue it with --replay logged" in refused.output
    assert sorted(p.name for p in (out / "cells").iterdir()) == cells
    replaced = runner.invoke(app, [*base, "--sparq-tuning", "fixed", "--force"])
    assert replaced.exit_code == 0, replaced.output
    names = sorted(p.name for p in (out / "cells").iterdir())
    assert names and all("-tfixed" in c for c in names)
    row = pq.read_table(out / "frontier.parquet").to_pylist()[0]
    assert row["sparq_cooldown"] == load_replay_log(tiny_no_oracle_run).config.query.cooldown  # the log's C
