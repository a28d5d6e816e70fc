"""``frontier --online``: the rule that adds seeds only where a verdict is undecided, and real online runs of a
small log end to end (resumable, nothing recomputed)."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.online.frontier import OnlinePlan, judge_pairs, next_seeds

from .conftest import tiny_config

runner = CliRunner()


def _plan(**changes) -> OnlinePlan:
    return OnlinePlan(log="log", log_run_id="tiny", budgets=(5.0,), policies=("no_oracle", "random", "always"),
                      first_seed=1, first_seeds=3, round_seeds=2,
                      max_seeds=12, **{"design": "anytime", **changes}).check()


def _outcomes(plan: OnlinePlan, n: int) -> dict:
    outcomes = {}
    for s in plan.seeds(n):
        outcomes[("random", 5.0, s)] = 0.3 + 0.01 * (s % 3)
        outcomes[("always", 5.0, s)] = 0.9 + 0.01 * (s % 3)
        outcomes[("no_oracle", 0.0, s)] = 0.3 + 0.01 * ((s + 1) % 3)
    return outcomes


def test_the_group_design_stops_a_clear_gap_at_its_first_look_and_grows_a_tie():
    plan = _plan(design="group", looks=(4, 8, 12))
    assert plan.planned_looks() == (4, 8, 12)
    verdicts = {v.policy: v for v in judge_pairs(plan, _outcomes(plan, 4))}
    assert verdicts["always"].decided and verdicts["always"].verdict == "better by more than the margin"
    assert not verdicts["no_oracle"].decided and verdicts["always"].design == "group"
    seeds = {cell: 4 for cell in plan.cells()}
    grown = next_seeds(plan, seeds, list(verdicts.values()))
    assert grown == {("no_oracle", 0.0): 8, ("random", 5.0): 8, ("always", 5.0): 4}
    assert verdicts["always"].diff == pytest.approx(0.6) and verdicts["always"].seeds == 4
    last = {v.policy: v for v in judge_pairs(plan, _outcomes(plan, 12))}
    assert next_seeds(plan, {cell: 12 for cell in plan.cells()}, list(last.values())) == {c: 12 for c in plan.cells()}


def test_the_plan_refuses_looks_it_cannot_use():
    from sparq_replay.replay.frontier import FrontierError

    with pytest.raises(FrontierError, match="last look"):
        _plan(design="group", looks=(4, 8))
    with pytest.raises(FrontierError, match="at least 3"):
        _plan(design="group", looks=(2, 12))
    with pytest.raises(FrontierError, match="outcome"):
        _plan(outcome="best")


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
        verdicts = {v.policy: v for v in judge_pairs(plan, outcomes)}
        assert verdicts["always"].decided is always_decided and verdicts["always"].seeds == n
        assert not verdicts["no_oracle"].decided
        seeds = {cell: n for cell in plan.cells()}
        grown = next_seeds(plan, seeds, list(verdicts.values()))
        assert grown[("no_oracle", 0.0)] == grown[("random", 5.0)] == min(n + 2, 12)
        assert grown[("always", 5.0)] == (n if always_decided else n + 2)
    # the anytime interval at 12 seeds clears zero, not the margin: "better", not "by more than the margin"
    assert verdicts["always"].verdict == "better" and 0 < verdicts["always"].diff_low <= 0.1


def test_the_plan_refuses_what_it_cannot_answer():
    from sparq_replay.replay.frontier import FrontierError

    with pytest.raises(FrontierError, match="include it"):
        OnlinePlan(log="log", log_run_id="tiny", budgets=(5.0,), policies=("always",), first_seed=1).check()
    with pytest.raises(FrontierError, match="first seeds"):
        OnlinePlan(log="log", log_run_id="tiny", budgets=(5.0,), policies=("random",), first_seed=1, first_seeds=5,
                   max_seeds=3).check()


def test_online_frontier_end_to_end_and_resumed(tmp_path):
    from sparq_replay.online.collect import collect_run

    config = tiny_config(steps=60)
    log = tmp_path / "runs" / collect_run(tmp_path / "runs", config, "no_oracle", 0).run_id
    out = tmp_path / "online"
    args = ["frontier", "--online", "--log", str(log), "--budgets", "20", "--policy", "random,always",
            "--first-seeds", "1", "--round-seeds", "1", "--max-seeds", "2", "--out", str(out), "--jobs", "1",
            "--design", "anytime"]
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
    assert (out / "frontier.html").exists() and "Success vs. budget online" in result.output + (
        out / "frontier.html").read_text()
    summary = pq.read_table(out / "summary.parquet").to_pylist()
    assert {(s["policy"], s["seeds"], s["source"]) for s in summary} == {("always", 2, "online"),
                                                                          ("random", 2, "online")}
    for s in summary:  # the anytime interval of the cell's own finals, not a bootstrap one
        from sparq_replay.stats.sequential import anytime_interval

        finals = [r["success_rate"] for r in runs if r["policy"] == s["policy"]]
        assert (s["success_rate"], s["success_rate_ci_low"], s["success_rate_ci_high"]) == anytime_interval(finals)
    assert "Online runs, 2 to 2 seeds per cell" in result.output
    table = runner.invoke(app, ["table", "--frontier", str(out), "--no-paper"], env={"COLUMNS": "200"})
    assert table.exit_code == 0 and "Table 1 from an online frontier's runs" in table.output, table.output
    assert "anytime-valid for success" in table.output and "replay estimate" not in table.output
    fixed = runner.invoke(app, [*args, "--design", "fixed"], env={"COLUMNS": "200"})  # the same runs, judged once
    assert fixed.exit_code == 0, fixed.output
    assert sorted(p.stat().st_mtime_ns for p in (out / "online").rglob("manifest.json")) == made
    (v,) = pq.read_table(out / "verdicts.parquet").to_pylist()
    from sparq_replay.stats.intervals import t_interval

    diffs = [f["success_rate"] - r["success_rate"] for f in runs for r in runs
             if f["policy"] == "always" and r["policy"] == "random" and f["seed"] == r["seed"]]
    assert (v["design"], v["rounds"]) == ("fixed", 1) and (v["diff"], v["diff_low"], v["diff_high"]) == t_interval(diffs)
    assert "A fixed design, 2 seeds a cell chosen before any run" in fixed.output
    assert verdict["exploratory_verdict"] and verdict["design"] == "anytime"  # it reached max seeds: exploratory


def _fake_replay_frontier(folder, log_run_id, rows):
    """A replay frontier's ``frontier.parquet`` with chosen cells: a fake, so that the replay's verdict the screen
    reads is certain (a real frontier of a tiny log says whatever its few cells say)."""
    import pyarrow as pa

    folder.mkdir(parents=True)
    cells = [{"policy": p, "budget_pct": b, "seed": s, "success_rate": v, "log_run_id": log_run_id}
             for p, b, s, v in rows]
    pq.write_table(pa.Table.from_pylist(cells), folder / "frontier.parquet")
    return folder


def test_the_screen_holds_what_the_replay_calls_worse_at_its_first_seeds(tmp_path):
    """The replay calls `always` far worse than random and no_oracle level with it: online, always keeps its one
    first seed while no_oracle (undecided) and random get a second; the table says which pair was screened."""
    from sparq_replay.online.collect import collect_run

    log = tmp_path / "runs" / collect_run(tmp_path / "runs", tiny_config(steps=60), "no_oracle", 0).run_id
    seeds = range(4)
    screen = _fake_replay_frontier(tmp_path / "replay", log.name,
                                   [("random", 20.0, s, 0.8 + 0.01 * s) for s in seeds]
                                   + [("always", 20.0, s, 0.1 + 0.01 * s) for s in seeds]
                                   + [("no_oracle", 0.0, s, 0.8 + 0.01 * ((s + 1) % 4)) for s in seeds])
    out = tmp_path / "online"
    args = ["frontier", "--online", "--log", str(log), "--budgets", "20", "--policy", "random,always,no_oracle",
            "--first-seeds", "1", "--round-seeds", "1", "--max-seeds", "2", "--out", str(out), "--jobs", "1",
            "--design", "anytime", "--screen", str(screen)]
    result = runner.invoke(app, args, env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    runs = sorted((r["policy"], r["seed"]) for r in pq.read_table(out / "runs.parquet").to_pylist())
    assert runs == [("always", 1), ("no_oracle", 1), ("no_oracle", 2), ("random", 1), ("random", 2)]
    verdicts = {v["policy"]: v for v in pq.read_table(out / "verdicts.parquet").to_pylist()}
    assert verdicts["always"]["screened"] and verdicts["always"]["replay_verdict"] == "worse by more than the margin"
    assert not verdicts["no_oracle"]["screened"] and verdicts["no_oracle"]["seeds"] == 2
    assert "Held at 1 seeds by the replay's screen" in result.output and "always @ 20 %" in result.output
    other = _fake_replay_frontier(tmp_path / "other", "another-log", [("random", 20.0, 0, 0.5)])
    bad = runner.invoke(app, [*args[:-1], str(other)])
    assert bad.exit_code == 2 and "not of" in bad.output


def test_the_group_design_end_to_end_with_its_plan(tmp_path):
    """The default design on real tiny runs: ``--plan`` forecasts and runs nothing; the run stops each pair at its
    first deciding look (or the last), its table names the design and the outcome, and an undecided pair gets the
    seeds a follow-up would need."""
    from sparq_replay.online.collect import collect_run

    log = tmp_path / "runs" / collect_run(tmp_path / "runs", tiny_config(steps=60), "no_oracle", 0).run_id
    out = tmp_path / "online"
    args = ["frontier", "--online", "--log", str(log), "--budgets", "20", "--policy", "random,always",
            "--looks", "3,4", "--out", str(out), "--jobs", "1", "--outcome", "last2"]
    planned = runner.invoke(app, [*args, "--plan"], env={"COLUMNS": "250"})
    assert planned.exit_code == 0, planned.output
    assert "plan: group design, looks at 3, 4 seeds" in planned.output and "core-hours" in planned.output
    assert not (out / "online").exists()  # --plan runs nothing
    result = runner.invoke(app, args, env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    (v,) = pq.read_table(out / "verdicts.parquet").to_pylist()
    assert v["design"] == "group" and v["outcome"] == "last2" and v["seeds"] in (3, 4)
    assert v["seeds"] == 3 if v["decided"] else v["seeds"] == 4
    assert "A group-sequential design: looks at 3, 4 seeds" in result.output
    assert "outcome: mean of the last 2 evaluations" in result.output
    if not v["decided"]:
        assert "a new fixed-n study would decide it" in result.output
    for bad, words in ((["--looks", "2,4"], "at least 3"), (["--looks", "3,x"], "--looks"),
                       (["--looks", "3,4", "--max-seeds", "5"], "not the last of --looks"),
                       (["--spending", "flat"], "--spending")):
        refused = runner.invoke(app, [*args[:8], *args[10:14], *bad])
        assert refused.exit_code == 2 and words in refused.output, refused.output
