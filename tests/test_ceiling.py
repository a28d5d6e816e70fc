"""The placement-ceiling search: its draws, its cells, its resume, its command line (on the tiny real log)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from sparq_replay.explain.ceiling import TIME_BINS, CeilingPlan, CeilingSettings, bins, draw, search
from sparq_replay.querying.gate import budget_queries
from sparq_replay.replay.runner import LocalRunner
from sparq_replay.replay.stream import load_replay_log


def test_draws_follow_the_weights_and_only_answered_steps(tiny_no_oracle_run):
    log = load_replay_log(tiny_no_oracle_run)
    time_bin, space_bin, eligible = bins(log)
    theta = np.zeros(TIME_BINS + 9)
    theta[0] = 50.0  # all the weight on the first tenth of training
    steps = draw(theta, time_bin, space_bin, eligible, 10, np.random.default_rng(0))
    assert len(steps) == len(set(steps)) == 10 and all(time_bin[s] == 0 for s in steps)
    assert all(eligible[s] for s in steps)
    flat = draw(np.zeros(TIME_BINS + 9), time_bin, space_bin, eligible, 10, np.random.default_rng(0))
    assert flat == draw(np.zeros(TIME_BINS + 9), time_bin, space_bin, eligible, 10, np.random.default_rng(0))
    assert len({time_bin[s] for s in flat}) > 1


def test_bad_plans_are_refused():
    with pytest.raises(ValueError, match="elite"):
        CeilingPlan(log="log", budget_pct=5.0, search_seed=100, check_seeds=(0,), population=4, elite=4)
    with pytest.raises(ValueError, match="apart from the search seed"):
        CeilingPlan(log="log", budget_pct=5.0, search_seed=0, check_seeds=(0, 1))


def test_search_runs_its_cells_remeasures_and_resumes(tiny_no_oracle_run, tmp_path):
    log = load_replay_log(tiny_no_oracle_run)
    plan = CeilingPlan.for_log(tiny_no_oracle_run, log, 10.0, check_seeds=2,
                               settings=CeilingSettings(population=4, elite=2, generations=2, eval_episodes=3))
    result = search(plan, log, LocalRunner(2), tmp_path)
    cells = sorted((tmp_path / "cells").iterdir())
    assert result.cells == len(cells) == 4 * 2 + 3 * 2  # 8 candidates, then best, mean and random on 2 seeds
    placed = [json.loads(c.read_text()) for c in cells if "Placement" in c.name]
    assert all(len(p["placement"]) == budget_queries(10.0, log.steps) for p in placed)
    assert all(p["queries_used"] == len(p["placement"]) for p in placed)  # every placed step was asked
    assert pq.read_table(tmp_path / "candidates.parquet").num_rows == 8
    assert pq.read_table(tmp_path / "check.parquet").num_rows == 6
    assert result.search_best == max(r["success_rate"] for r in result.history)
    assert sum(result.time_share) == pytest.approx(1.0)
    before = {c.name: c.stat().st_mtime_ns for c in cells}
    again = search(plan, log, LocalRunner(2), tmp_path)
    assert again == result and {c.name: c.stat().st_mtime_ns for c in (tmp_path / "cells").iterdir()} == before


def test_ceiling_cli_bad_input_is_one_line(tiny_no_oracle_run, tmp_path):
    from typer.testing import CliRunner

    from sparq_replay.cli import app

    done = CliRunner().invoke(app, ["ceiling", "--log", str(tiny_no_oracle_run), "--out", str(tmp_path),
                                    "--population", "4", "--elite", "4"])  # in this process: no ~7 s of imports
    assert done.exit_code == 2 and done.stderr.strip().count("\n") == 0 and "elite" in done.stderr, done.output
