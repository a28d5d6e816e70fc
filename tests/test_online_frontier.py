"""``frontier --online``: the rule that adds seeds only where a verdict is undecided, and real online runs of a
small log end to end (resumable, nothing recomputed)."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.online_frontier import OnlinePlan, judge_pairs, next_seeds

from .conftest import tiny_config

runner = CliRunner()


def _plan(**changes) -> OnlinePlan:
    return OnlinePlan("log", "tiny", (5.0,), ("no_oracle", "random", "always"), 1, first_seeds=3, round_seeds=2,
                      max_seeds=12, **changes).check()


def test_a_clear_gap_is_decided_and_a_tie_gets_more_seeds():
    """Real outcomes would do; known ones make the rule's two branches certain: `always` a full 0.6 above random on
    every seed (decided once the anytime interval is narrow enough), no_oracle level with random (undecided at few
    seeds: more seeds for it and for random, never past max_seeds)."""
    plan = _plan()
    for n, always_decided in ((3, False), (12, True)):
        outcomes = {}
        for s in plan.seeds(n):
            outcomes[("random", 5.0, s)] = 0.3 + 0.01 * (s % 3)
            outcomes[("always", 5.0, s)] = 0.9 + 0.01 * (s % 3)
            outcomes[("no_oracle", 0.0, s)] = 0.3 + 0.01 * ((s + 1) % 3)
        verdicts = {v["policy"]: v for v in judge_pairs(plan, outcomes)}
        assert verdicts["always"]["decided"] is always_decided and verdicts["always"]["seeds"] == n
        assert not verdicts["no_oracle"]["decided"]
        seeds = {cell: n for cell in plan.cells()}
        grown = next_seeds(plan, seeds, list(verdicts.values()))
        assert grown[("no_oracle", 0.0)] == grown[("random", 5.0)] == min(n + 2, 12)
        assert grown[("always", 5.0)] == (n if always_decided else n + 2)
    assert verdicts["always"]["verdict"] == "better by more than the margin" and verdicts["always"]["diff_low"] > 0


def test_the_plan_refuses_what_it_cannot_answer():
    from sparq_replay.replay.frontier import FrontierError

    with pytest.raises(FrontierError, match="include it"):
        OnlinePlan("log", "tiny", (5.0,), ("always",), 1).check()
    with pytest.raises(FrontierError, match="first seeds"):
        OnlinePlan("log", "tiny", (5.0,), ("random",), 1, first_seeds=5, max_seeds=3).check()


def test_online_frontier_end_to_end_and_resumed(tmp_path):
    from sparq_replay.collect import collect_run

    config = tiny_config(steps=60)
    log = tmp_path / "runs" / collect_run(tmp_path / "runs", config, "no_oracle", 0).run_id
    out = tmp_path / "online"
    args = ["frontier", "--online", "--log", str(log), "--budgets", "20", "--policy", "random,always",
            "--first-seeds", "1", "--round-seeds", "1", "--max-seeds", "2", "--out", str(out), "--jobs", "1"]
    result = runner.invoke(app, args, env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "Online runs, not replay estimates" in result.output and "against 4 for a fixed design" in result.output
    runs = pq.read_table(out / "runs.parquet").to_pylist()
    assert sorted((r["policy"], r["seed"]) for r in runs) == [("always", 1), ("always", 2), ("random", 1),
                                                              ("random", 2)]
    assert all(r["final_step"] == 60 for r in runs)
    (verdict,) = pq.read_table(out / "verdicts.parquet").to_pylist()
    assert verdict["seeds"] == 2 and verdict["rounds"] == 2 and not verdict["decided"]  # 2 seeds decide nothing
    made = sorted(p.stat().st_mtime_ns for p in (out / "online").rglob("manifest.json"))
    again = runner.invoke(app, args, env={"COLUMNS": "200"})
    assert again.exit_code == 0, again.output
    assert sorted(p.stat().st_mtime_ns for p in (out / "online").rglob("manifest.json")) == made  # nothing re-run
    assert pq.read_table(out / "verdicts.parquet").to_pylist() == [verdict]
    bad = runner.invoke(app, [*args, "--cubes", "fresh"])
    assert bad.exit_code == 2 and "cubes: 'log' -> 'fresh'" in bad.output
