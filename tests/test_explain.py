"""The explainer: every measure on inputs whose answer is known, the pipeline on the tiny log, the report in
a real headless browser."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.explain.ceiling import CeilingSettings
from sparq_replay.explain.findings import query_value, sparq_anatomy
from sparq_replay.explain.measures import allocation, crossing, n95, uniformity_index
from sparq_replay.replay.stream import load_replay_log

runner = CliRunner()
#: The chain's attempt model on few physics draws: the explainer's default replay, at a test's cost.
CHAIN = ["--attempt-draws", "300"]
#: The wiring tests replay logged: they test where a finding goes, not the replay, and reuse the frontier's cells.
LOGGED = ["--replay", "logged"]


def test_uniformity_index_known_answers():
    assert uniformity_index([1, 1, 1, 1]) == pytest.approx(1.0)
    assert uniformity_index([0, 0, 5, 0, 0, 0, 0, 0, 0, 0]) == pytest.approx(0.0)  # all gain in one decile
    assert 0.0 < uniformity_index([3, 1, 1, 1]) < 1.0
    assert uniformity_index([-1, 0, 2, 0]) == pytest.approx(0.0)  # losses hold no value
    assert math.isnan(uniformity_index([0, 0]))


def test_crossing_and_n95():
    assert crossing([0, 10, 100], [0.0, 0.5, 1.0], 0.5) == pytest.approx(10)
    assert crossing([0, 10, 100], [0.6, 0.8, 1.0], 0.5) == 0
    assert math.isnan(crossing([0, 10], [0.1, 0.2], 0.9))
    x = math.expm1((math.log1p(10) + math.log1p(100)) / 2)  # halfway in log(1 + n)
    assert crossing([0, 10, 100], [0.0, 0.5, 1.0], 0.75) == pytest.approx(x)
    success = np.array([[0.0, 0.5, 1.0, 1.0], [0.0, 0.5, 1.0, 1.0]])
    sat = n95([0, 4, 16, 64], success)
    assert sat.plateau == 1.0 and 4 < sat.n95 < 16 and sat.n95_ci_low == pytest.approx(sat.n95)


def test_allocation_sees_a_burst_and_a_smooth_stream():
    burst = allocation(list(range(500, 520)), steps=1000, window=100)
    assert burst.largest_burst == 20 and burst.fano > 5 and burst.longest_gap == 500
    smooth = allocation(list(range(0, 1000, 50)), steps=1000, window=100)
    assert smooth.largest_burst == 2 and smooth.fano == 0.0 and smooth.longest_gap == 49
    none = allocation([], steps=300, window=100)
    assert none.queries == 0 and none.longest_gap == 300 and math.isnan(none.fano)


def _gain_in_first_decile(log):
    """A copy of the log's arrays where only the first tenth of training has any counterfactual gain."""
    import dataclasses

    n = log.steps
    early = np.arange(n) < n // 10
    oracle = dataclasses.replace(log.oracle, success=early.copy(), reward=np.where(early, 1.0, 0.0))
    learner = dataclasses.replace(log.learner, success=np.zeros(n, bool), reward=np.zeros(n))
    return dataclasses.replace(log, oracle=oracle, learner=learner, abstained=np.zeros(n, bool))


def test_query_value_on_a_log_with_all_gain_in_one_decile(tiny_no_oracle_run):
    log = _gain_in_first_decile(load_replay_log(tiny_no_oracle_run))
    f = query_value(log)
    assert f.numbers["uniformity_time"] == pytest.approx(0.0)
    assert f.numbers["by_time"][0]["success_gain"] == pytest.approx(1.0)
    assert all(d["success_gain"] == 0 for d in f.numbers["by_time"][1:])


def test_sparq_anatomy_counts_reasons_and_gain(tiny_no_oracle_run):
    log = _gain_in_first_decile(load_replay_log(tiny_no_oracle_run))
    queries = [{"policy": "sparq", "budget_pct": 5.0, "seed": 0, "step": s, "reason": r}
               for s, r in [(1, "stagnation"), (2, "stagnation"), (3, "worsening"), (200, "stagnation")]]
    f = sparq_anatomy(queries, log, 5.0)
    assert f.numbers["reasons"] == {"stagnation": 3, "worsening": 1}
    assert f.numbers["queried_gain"] == pytest.approx(0.75)  # three of four queries sit in the gainful decile
    assert f.numbers["correlation"][0] > 0


@pytest.fixture(scope="module")
def report(tiny_no_oracle_run, tiny_frontier, tmp_path_factory):
    """The whole pipeline on the tiny log, reusing the session's tiny frontier (2 seeds, a short grid)."""
    _, store = tiny_frontier
    out = tmp_path_factory.mktemp("explain")
    result = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--frontier", str(store.folder),
                                 "--out", str(out), "--seeds", "1", "--grid-points", "3", "--headroom-points", "1",
                                 "--jobs", "2", "--window", "20", *CHAIN], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return out, result.output


def test_explain_writes_every_finding(report):
    out, output = report
    findings = json.loads((out / "findings.json").read_text())
    assert [f["key"] for f in findings] == ["label_efficiency", "placement_headroom", "query_value",
                                            "sparq_anatomy", "temporal_allocation", "forgetting"]
    for f in findings:
        assert f["sentence"] and (out / "figures" / f"{f['key']}.json").exists()
        assert (out / "figures" / f"{f['key']}.png").stat().st_size > 1000
    md = (out / "report.md").read_text()
    assert "n95" in md and "figures/label_efficiency.png" in md
    assert "n95 =" in output


def test_under_the_chain_each_sentence_names_its_replay_and_the_log_reading_cells_stay_logged(report, tiny_frontier):
    """Issue 49: the causal cells are chain replays (in the report's own cells-chain folder, as no chain frontier
    is given); hindsight and SPARQ's anatomy read the log's steps, so theirs are logged, in the logged frontier."""
    import pyarrow.parquet as pq

    out, _ = report
    _, store = tiny_frontier
    findings = {f["key"]: f for f in json.loads((out / "findings.json").read_text())}
    assert findings["label_efficiency"]["sentence"].endswith("[chain replay]")
    assert findings["placement_headroom"]["numbers"]["made_by"].startswith("chain replay; hindsight against random: "
                                                                           "logged replay")
    assert findings["sparq_anatomy"]["numbers"]["made_by"].startswith("logged replay")
    assert "made_by" not in findings["query_value"]["numbers"]  # from the log itself, no replay
    chain = {(r["policy"], r["model_attempts"] is not None)  # a chain cell's trust figure: null elsewhere
             for f in (out / "cells-chain" / "cells").glob("*.frontier.parquet") for r in pq.read_table(f).to_pylist()}
    assert {p for p, _ in chain} == {"no_oracle", "random", "sparq", "uncertainty", "always"}
    assert {m for _, m in chain} == {True}
    logged = {r["policy"] for f in (store.folder / "cells").glob("*.frontier.parquet")
              for r in pq.read_table(f).to_pylist()}
    assert "hindsight" in logged
    assert "The replay cells are chain replays." in (out / "report.md").read_text()


def test_explain_refuses_attempt_draws_without_the_chain(tiny_no_oracle_run, tmp_path):
    r = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--out", str(tmp_path), "--replay", "logged",
                            *CHAIN])
    assert r.exit_code == 2 and "attempt_draws" in r.output.replace("-", "_")


def test_explain_reuses_finished_cells(report, tiny_no_oracle_run, tiny_frontier):
    out, _ = report
    _, store = tiny_frontier
    before = {p.name: p.stat().st_mtime_ns for p in (store.folder / "cells").glob("*.frontier.parquet")}
    result = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--frontier", str(store.folder),
                                 "--out", str(out), "--seeds", "1", "--grid-points", "3", "--headroom-points", "1",
                                 "--jobs", "1", "--window", "20", *CHAIN])
    assert result.exit_code == 0, result.output
    after = {p.name: p.stat().st_mtime_ns for p in (store.folder / "cells").glob("*.frontier.parquet")}
    assert after == before  # nothing recomputed, nothing added


def test_scenario_e_joins_the_report_with_the_explainers_pool_budget_and_seeds(report, tiny_no_oracle_run,
                                                                                  tiny_frontier, monkeypatch, tmp_path):
    """The wiring only: ``stability_finding`` is replaced by a recorder (its own runs are real and tested in
    tests/test_stability.py; here they would cost 8 online runs a seed), and the finding must reach the report."""
    import sparq_replay.explain.run as run_mod
    from sparq_replay.report.writer import Finding

    _, store = tiny_frontier  # ``report`` first: its cells are reused, so only the report is written here
    out = tmp_path / "explain"
    seen = {}

    def recorder(base, folder, budget, seeds, pool, progress=None):
        seen.update(name=base.name, folder=folder, budget=budget, seeds=seeds, slots=pool.slots)
        return Finding("aim_observed", "7e. test", "recorded")

    monkeypatch.setattr(run_mod, "stability_finding", recorder)
    result = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--frontier", str(store.folder),
                                 "--out", str(out), "--seeds", "1", "--grid-points", "3", "--headroom-points", "1",
                                 "--jobs", "2", "--window", "20", *LOGGED, "--scenarios", "e", "--budgets", "5,20"])
    assert result.exit_code == 0, result.output
    assert seen == {"name": "scen-e", "folder": out / "scenarios" / "e", "budget": 5.0, "seeds": (0,), "slots": 2}
    keys = [f["key"] for f in json.loads((out / "findings.json").read_text())]
    assert keys[-1] == "aim_observed" and "scenarios" not in keys


def test_report_renders_in_headless_chromium(report, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    out, _ = report
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
           "--virtual-time-budget=5000", "--dump-dom", (out / "report.html").as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    assert dom.count("<section") == 6
    assert dom.count("<svg") >= 5
    # Marks drawn: every chart has paths (lines, bars, areas) with geometry.
    assert dom.count("<path") >= 20 and 'd="M' in dom
    assert "http://" not in dom.replace("http://www.w3.org", "")  # nothing fetched from the network


def test_explain_bad_input(tiny_no_oracle_run, tmp_path):
    r = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--scenarios", "z", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown scenario" in r.output and "a, b, c, d, e" in r.output
    r = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--frontier", str(tmp_path)])
    assert r.exit_code == 2 and "not a frontier results folder" in r.output
    r = runner.invoke(app, ["explain", "--runs", str(tmp_path / "none")])
    assert r.exit_code == 2 and "no runs folder" in r.output


def test_scenario_configs_load_and_change_one_thing():
    from sparq_replay.config import CampaignConfig, load_campaign
    from sparq_replay.explain.scenarios import SCENARIOS, campaigns_dir

    base = CampaignConfig()
    changed = {}
    for key, (_, file) in SCENARIOS.items():
        cfg = load_campaign(campaigns_dir() / file)
        changed[key] = (cfg.env != base.env, cfg.oracle != base.oracle)
    assert changed == {"a": (True, False), "b": (True, False), "c": (True, False), "d": (False, True)}


def test_scenario_observations(tmp_path):
    """(a) hard-strip cubes are seen shifted, others not; (b) after the shift episode every cube is."""
    from sparq_replay.config import EnvConfig
    from sparq_replay.sim.env import PickCubeEnv
    from sparq_replay.sim.task import to_normalised

    env = PickCubeEnv(EnvConfig(hard_fraction=1.0))
    obs, _ = env.reset(seed=0)
    x, y = env.cube_xy()
    assert 0.11 <= y <= 0.15 and np.allclose(obs, to_normalised(x, y + 0.05))
    env.close()
    env = PickCubeEnv(EnvConfig(shift_episode=2, shift_obs=0.04))
    for k in range(4):
        obs, _ = env.reset(seed=0) if k == 0 else env.reset()
        x, y = env.cube_xy()
        assert np.allclose(obs, to_normalised(x, y + (0.04 if k >= 2 else 0.0)))
    env.close()


def test_forgetting_measures_the_fall_after_the_last_label():
    """Constructed cells: 'always' peaks early and falls 0.4 (+-0.05 by seed) after labels that end at step 9;
    'random' keeps rising with labels to step 89; 100 steps, evaluations at 25, 50, 75, 100."""
    from sparq_replay.explain.findings import forgetting

    curves, queries = [], []
    for seed in range(6):
        wobble = 0.05 * (seed % 3 - 1)
        for policy, values, last in (("always", [0.9, 0.8, 0.6, 0.5 + wobble], 9),
                                     ("random", [0.5, 0.6, 0.7, 0.7 + wobble / 5], 89)):
            curves += [{"policy": policy, "budget_pct": 10.0, "seed": seed, "step": s, "success_rate": v}
                       for s, v in zip((25, 50, 75, 100), values, strict=True)]
            queries += [{"policy": policy, "budget_pct": 10.0, "seed": seed, "step": q} for q in (last - 5, last)]
    f = forgetting(curves, queries, 100, 10.0)
    assert f.numbers["always"]["drop"][0] == pytest.approx(0.4)
    assert f.numbers["random"]["drop"][0] == pytest.approx(0.0, abs=0.011)
    assert f.numbers["always"]["since_last_label_pct"] == pytest.approx(90.0)
    assert f.numbers["random"]["since_last_label_pct"] == pytest.approx(10.0)
    assert f.numbers["always"]["drop_minus_random"][1] > 0.3  # the interval is far above zero
    assert "a fall larger than random's" in f.sentence and "last label 10 % into training" in f.sentence


def test_sweep_points_change_one_thing_each():
    from sparq_replay.config import load_campaign
    from sparq_replay.explain.scenarios import campaigns_dir
    from sparq_replay.explain.sweep import AXES, point_config

    for axis, points in AXES.items():
        for p in points:
            config, base = point_config(p), load_campaign(campaigns_dir() / p.base)
            assert config.name == p.log_name and config.steps == base.steps, axis
            changed = {k for k, v in dataclasses.asdict(config.env).items() if v != dataclasses.asdict(base.env)[k]}
            changed |= {k for k, v in dataclasses.asdict(config.oracle).items()
                        if v != dataclasses.asdict(base.oracle)[k]}
            assert changed <= set(p.env) | set(p.oracle), (axis, changed)
    assert [p.env["hard_fraction"] for p in AXES["rarity"]] == [0.15, 0.05, 0.02]
    assert len({p.log_name for p in AXES["budget"]}) == 1  # budget points share one log


def test_sweep_verdicts_follow_the_rule(monkeypatch, tmp_path):
    """The phase diagram's assembly on constructed differences. run_point is replaced because the real one
    collects a 2,000-step log and trains 37 cells per point (the sweep itself is an experiment, docs/explain.md);
    what is tested here is only how its numbers become verdicts and sentences."""
    from sparq_replay.explain import sweep

    def fake_point(point, out, seeds, runner, eval_episodes, ceiling, progress=None):
        strong = point.label == "2 % of cubes"
        return {"axis": point.axis, "label": point.label, "key": point.key, "budget": point.budget_pct, "steps": 2000,
                "random": (0.5, 0.4, 0.6), "ceiling_cells": 25,
                "diffs": {"sparq": (0.25, 0.12, 0.38) if strong else (0.02, -0.05, 0.08),
                          "uncertainty": (-0.2, -0.3, -0.12), "hindsight": (0.0, -0.2, 0.2),
                          "ceiling": (0.3, 0.2, 0.4)}}

    monkeypatch.setattr(sweep, "run_point", fake_point)
    f = sweep.sweep_finding(("rarity",), tmp_path, (0, 1, 2), None, 3, CeilingSettings())
    assert f.sentence.startswith("Random's parity breaks at: rarity 2 % of cubes (sparq).")
    kinds = {(r["label"], k): v for r in f.numbers["points"] for k, v in r["verdicts"].items()}
    assert kinds[("15 % of cubes", "sparq")] == "equivalent"
    assert kinds[("15 % of cubes", "uncertainty")] == "worse by more than the margin"
    assert kinds[("2 % of cubes", "ceiling")] == "better by more than the margin"
    f = sweep.sweep_finding(("shift",), tmp_path, (0, 1, 2), None, 3, CeilingSettings())
    assert f.sentence.startswith("No point breaks Random's parity")


@pytest.mark.slow  # ~35 s of a log and 4 online runs; their pool and layout are the online frontier's, tested there
def test_the_interventions_run_online_and_judge_each_pair_from_the_runs_files(tmp_path):
    """Two arms of the episode intervention online on a small log (2 seeds, 80 steps): the runs are the online
    frontier's layout and config, every label of an arm falls where the arm allows, and the comparison's numbers
    are recomputed here from the runs' own evaluations; a second call runs nothing."""
    from sparq_replay.cluster.pool import LocalPool
    from sparq_replay.explain.interventions import measure, plan_runs
    from sparq_replay.log.reader import open_run
    from sparq_replay.online.collect import collect_run
    from sparq_replay.online.runs import run_online
    from sparq_replay.stats.intervals import paired
    from tests.conftest import tiny_config

    config = tiny_config(steps=80, learner=dataclasses.replace(tiny_config().learner, learning_starts=30),
                         eval=dataclasses.replace(tiny_config().eval, every=40, episodes=2))
    log_dir = tmp_path / "runs" / collect_run(tmp_path / "runs", config, "no_oracle", 0).run_id
    log = load_replay_log(log_dir)
    runs = plan_runs(log, tmp_path / "iv", 20.0, (1, 2), arms=("first-attempts", "late-attempts"))
    run_online(runs, LocalPool(2))
    assert all(r.run_dir.parent == (tmp_path / "iv" / "online" / "log" / "b20").resolve() for r in runs)
    finals = {}
    for r in runs:
        steps = open_run(r.run_dir, require_complete=True).read("steps").to_pylist()
        attempts = {s["t"] for s in steps if s["queried"]}
        assert attempts and (attempts == {0} if r.policy == "first-attempts" else min(attempts) >= 3)
        evals = sorted(open_run(r.run_dir).read("evals").to_pylist(), key=lambda e: e["step"])
        finals[(r.policy, r.seed)] = evals[-1]["success_rate"]
    numbers = measure(runs)
    (c,) = numbers["comparisons"]
    expected = paired({s: finals[("first-attempts", s)] for s in (1, 2)},
                      {s: finals[("late-attempts", s)] for s in (1, 2)})
    assert (c["arm"], c["against"], c["final"]["seeds"]) == ("first-attempts", "late-attempts", 2)
    assert c["final"]["diff"] == pytest.approx(expected.mean)
    assert numbers["arms"]["first-attempts"]["label_attempt"] == 0.0
    mtimes = [(r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs]
    run_online(runs, LocalPool(2))
    assert mtimes == [(r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs]
    from sparq_replay.explain.interventions import replay_view
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.walk import walk_cells

    specs = [CellSpec(a, 20.0, s, str(log_dir), curve_points=1, eval_episodes=2)
             for a in ("first-attempts", "late-attempts") for s in (0, 1)]
    cells = [r.row for r in walk_cells(specs, log)[0]]
    (view,) = replay_view(numbers, cells)["comparisons"]
    by = {(c["policy"], c["seed"]): c["success_rate"] for c in cells}
    assert view["diff"] == pytest.approx(paired({s: by[("first-attempts", s)] for s in (0, 1)},
                                                {s: by[("late-attempts", s)] for s in (0, 1)}).mean)


def test_the_replay_minus_online_gap_resamples_each_side_on_its_own():
    from sparq_replay.explain.online_counterparts import gap, online_grid

    g = gap([1.0, 1.0, 1.0], [0.0, 0.0])
    assert (g.diff, g.low, g.high, g.verdict) == (1.0, 1.0, 1.0, "optimistic")
    g = gap([0.6, 0.8, 0.7, 0.9], [0.7, 0.8, 0.6, 0.9, 0.75])
    assert g.diff == pytest.approx(0.75 - 0.75) and g.low < 0 < g.high and g.verdict == "agrees"
    assert (g.replay_seeds, g.online_seeds) == (4, 5)
    assert gap([0.5], [0.4]).verdict == "too few seeds"
    assert online_grid((5.0, 10.0, 20.0)) == (1.0, 2.5, 5.0, 10.0, 20.0)


@pytest.mark.slow  # ~30 s of online runs and cells; the counterparts' assembly is tested on known numbers above
def test_the_online_counterparts_run_the_replay_findings_designs_online_and_set_them_beside_the_replay(tmp_path):
    """Label efficiency, headroom and forgetting on a small log (80 steps, one online seed and two replay seeds,
    one requested budget): every design cell is an online run in the shared layout, each number both sides have is
    recomputed here from the runs' and cells' own tables, and a second call runs nothing."""
    from sparq_replay.cluster.pool import LocalPool
    from sparq_replay.explain.online_counterparts import counterparts_finding, designs, plan_runs
    from sparq_replay.log.reader import open_run
    from sparq_replay.online.collect import collect_run
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.walk import walk_cells
    from sparq_replay.stats.intervals import paired
    from tests.conftest import tiny_config

    config = tiny_config(steps=80, learner=dataclasses.replace(tiny_config().learner, learning_starts=30),
                         eval=dataclasses.replace(tiny_config().eval, every=40, episodes=2))
    log_dir = tmp_path / "runs" / collect_run(tmp_path / "runs", config, "no_oracle", 0).run_id
    log = load_replay_log(log_dir)
    requested = (20.0,)
    cells = designs(requested)
    assert cells == [("no_oracle", 0.0), ("random", 1.0), ("random", 2.5), ("always", 20.0), ("random", 20.0),
                     ("sparq", 20.0), ("uncertainty", 20.0)]
    specs = [CellSpec(p, b, s, str(log_dir), curve_points=2, eval_episodes=2) for p, b in cells for s in (0, 1)]
    walked = walk_cells(specs, log)
    rows = [r.row for r in walked[0]]
    replay = {"rows": rows, "curves": [c for r in walked[0] for c in r.curve],
              "queries": [{"policy": r.row["policy"], "budget_pct": r.row["budget_pct"], "seed": r.row["seed"],
                           "step": q} for r in walked[0] for q in r.queries]}
    f = counterparts_finding(log, tmp_path / "cp", requested, (1,), replay, LocalPool(2))
    runs = plan_runs(log, tmp_path / "cp", requested, (1,))
    assert len(runs) == 7
    final, evals = {}, {}
    for r in runs:
        assert r.run_dir.parent == (tmp_path / "cp" / "online" / "log" / f"b{r.budget_pct:g}").resolve()
        ev = sorted((e["step"], e["success_rate"]) for e in open_run(r.run_dir).read("evals").to_pylist())
        final[(r.policy, r.budget_pct, r.seed)] = ev[-1][1]
        evals[(r.policy, r.budget_pct, r.seed)] = ev
    by = {(c["policy"], c["budget_pct"], c["seed"]): c["success_rate"] for c in rows}
    top = f.numbers["grid"][-1]
    assert (top["policy"], top["budget_pct"]) == ("random", 20.0)
    want = np.mean([by[("random", 20.0, s)] for s in (0, 1)]) - final[("random", 20.0, 1)]
    assert top["diff"] == pytest.approx(want)
    (sparq,) = [h for h in f.numbers["headroom"] if h["policy"] == "sparq"]
    assert sparq["online"]["diff"] == pytest.approx(final[("sparq", 20.0, 1)] - final[("random", 20.0, 1)])
    assert sparq["replay"]["diff"] == pytest.approx(paired({s: by[("sparq", 20.0, s)] for s in (0, 1)},
                                                           {s: by[("random", 20.0, s)] for s in (0, 1)}).mean)
    (always,) = [x for x in f.numbers["forgetting"] if x["policy"] == "always"]
    ev = evals[("always", 20.0, 1)]
    assert always["online"] == pytest.approx(max(v for _, v in ev) - ev[-1][1])
    assert f.numbers["label_efficiency"]["online"]["labels"] == [0, 0, 2, 16]  # budget_queries rounds down
    assert "Replay numbers are estimates" in f.sentence
    mtimes = [(r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs]
    counterparts_finding(log, tmp_path / "cp", requested, (1,), replay, LocalPool(2))
    assert mtimes == [(r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs]


def test_online_counterparts_open_the_report_and_say_their_cost_first(report, tiny_no_oracle_run, tiny_frontier,
                                                                     monkeypatch, tmp_path):
    """The wiring only: ``counterparts_finding`` is replaced by a recorder (its runs are real and checked in the
    test above); the cost line comes before any run, the replay side holds every design cell, the finding leads."""
    import sparq_replay.explain.run as run_mod
    from sparq_replay.explain.online_counterparts import designs
    from sparq_replay.report.writer import Finding

    _, store = tiny_frontier
    out = tmp_path / "explain"
    seen = {}

    def recorder(log, folder, requested, seeds, replay, pool, progress=None):
        seen.update(folder=folder, requested=requested, seeds=seeds,
                    cells={(r["policy"], r["budget_pct"]) for r in replay["rows"]})
        return Finding("online_counterparts", "online", "recorded")

    monkeypatch.setattr(run_mod, "counterparts_finding", recorder)
    result = runner.invoke(app, ["explain", "--log", str(tiny_no_oracle_run), "--frontier", str(store.folder),
                                 "--out", str(out), "--seeds", "1", "--grid-points", "3", "--headroom-points", "1",
                                 "--jobs", "2", "--window", "20", *LOGGED, "--budgets", "5,20", "--online-counterparts", "2"],
                           env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    n = 2 * len(designs((5.0, 20.0)))  # no_oracle, random at 1, 2.5, 5, 20, two policies at 5 and 20, always at 5
    assert n == 20 and f"online runs of 240 steps to make: online counterparts {n} of {n} ({n} in all)" in result.output
    assert seen["folder"] == out / "online" and seen["seeds"] == (1, 2) and seen["requested"] == (5.0, 20.0)
    assert seen["cells"] == set(designs((5.0, 20.0)))
    keys = [f["key"] for f in json.loads((out / "findings.json").read_text())]
    assert keys[0] == "online_counterparts"


def test_the_headline_states_only_the_links_the_online_runs_decide():
    from sparq_replay.explain.headline import headline
    from sparq_replay.report.writer import Finding

    def comp(arm, against, diff, low, high):
        return {"question": "q", "arm": arm, "against": against,
                "final": {"diff": diff, "low": low, "high": high, "seeds": 10}}

    arms = {a: {"final": [m, m - 0.05, m + 0.05], "label_attempt": t, "label_position": 0.5, "labels": 300.0,
                "seeds": 10} for a, m, t in [("random", 0.7, 1.3), ("sparq", 0.7, 1.8), ("always", 0.9, 0.0)]}
    numbers = {"arms": arms, "comparisons": [comp("first-attempts", "any-attempt", 0.19, 0.13, 0.27),
                                             comp("front-loaded", "back-loaded", 0.03, -0.06, 0.12),
                                             comp("any-attempt", "random", -0.05, -0.14, 0.04)],
               "replay": {"comparisons": [{"arm": "front-loaded", "against": "back-loaded", "diff": 0.13,
                                           "low": 0.09, "high": 0.18, "verdict": "better by more than the margin"}]}}
    h = headline([Finding("label_efficiency", "1", "s"), Finding("interventions", "8", "s", None, numbers)])
    assert h.key == "headline" and len(h.numbers["supported"]) == 1
    assert h.numbers["supported"][0].startswith("labels on first attempts are worth more")
    assert h.numbers["not_decided"] == ["front-loaded − back-loaded +0.03 [95 % CI -0.06, +0.12] (undecided, 10 seeds)"]
    assert h.numbers["replay_only"][0].startswith("front-loaded − back-loaded +0.13")
    assert "later in the episode, where the interventions say labels count least" in h.sentence
    assert headline([Finding("label_efficiency", "1", "s")]) is None
