"""`validate`: real online runs and real replay cells of the tiny log, compared, ranked and decomposed."""

from __future__ import annotations

import dataclasses
import math

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.cluster.pool import LocalPool
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.replay.runner import LocalRunner, PoolRunner
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.stats.intervals import replay_verdict as verdict
from sparq_replay.validate.analysis import decompose, outcomes, paired, ranks
from sparq_replay.validate.plan import ValidationError, ValidationPlan, ValidationSettings
from sparq_replay.validate.run import validate

from .test_state import V1_LOG


@pytest.fixture(scope="module")
def validation(short_no_oracle_run, tmp_path_factory):
    """Random at 20 % validated on the short log (80 steps): 2 seeds, 4 online runs, the replay's cells."""
    log = load_replay_log(short_no_oracle_run)
    # The decomposition's modes (logged, own): the chain's validation is tests/test_chain_product.py's.
    plan = ValidationPlan.for_log(short_no_oracle_run, log, ("random",), (20.0,), 2,
                                  ValidationSettings(replays=(ReplayMode.LOGGED, ReplayMode.OWN)))
    folder = tmp_path_factory.mktemp("validate")
    pool = LocalPool(2)  # one pool of workers for the replay cells and the online runs
    result = validate(plan, log, folder, PoolRunner(pool), pool)
    return log, plan, folder, result


def test_online_runs_use_the_replays_rule_and_the_cubes_asked(validation):
    log, plan, folder, _ = validation
    assert plan.seeds == (1, 2)
    runs = plan.online_runs(log, folder)
    assert len(runs) == 4
    log_cubes = log.cube_pose[log.t == 0][:3, :2].tolist()
    for run in runs:
        manifest = Manifest.load(run.run_dir)
        cfg = manifest.config
        assert manifest.status == "complete" and manifest.seed == run.seed and manifest.budget == 16  # 20 % of 80 steps
        assert cfg["query"]["random_p"] == 0.2 and cfg["log"]["dense"] is False
        steps = open_run(run.run_dir).read("steps")
        first = [r for r in steps.to_pylist() if r["t"] == 0][:3]
        cubes = [[r["cube_x"], r["cube_y"]] for r in first]
        assert (cubes == log_cubes) == (run.arm == "log"), run


def test_the_tables_hold_every_source_seed_and_comparison(validation):
    _, _, folder, result = validation
    rows = pq.read_table(folder / "validation.parquet").to_pylist()
    sources = {r["source"] for r in rows}
    assert sources == {"online:log", "online:fresh", "replay:logged", "replay:own"}
    assert all(r["final_step"] == 80 and r["steady_evals"] == 2 for r in rows)
    assert len(rows) == 4 * 2
    assert len(result.comparison) == 2 * 2 * 2  # replay modes x cubes x outcomes
    assert {p["part"] for p in result.decomposition} == {"total", "actions", "states", "cube sequence"}
    for name in ("report.html", "report.md", "tables.md", "summary.parquet", "ranks.parquet", "decomposition.parquet"):
        assert (folder / name).is_file(), name
    assert "<svg" in (folder / "report.html").read_text()


def test_a_second_validation_resumes_and_gives_the_same_tables(validation):
    log, plan, folder, result = validation
    runs = plan.online_runs(log, folder)
    before = {r.run_dir: Manifest.load(r.run_dir).updated for r in runs}
    again = validate(plan, log, folder, LocalRunner(1), LocalPool(1))
    assert {r.run_dir: Manifest.load(r.run_dir).updated for r in runs} == before  # nothing was run again
    strip = lambda rows: [{k: v for k, v in r.items() if not (isinstance(v, float) and math.isnan(v))} for r in rows]  # noqa: E731
    assert strip(again.comparison) == strip(result.comparison)


def test_parts_add_up_to_the_total_seed_by_seed():
    rows = []
    values = {"replay:logged": [0.9, 0.8, 0.7], "replay:own": [0.7, 0.7, 0.6], "online:log": [0.6, 0.5, 0.6],
              "online:fresh": [0.5, 0.5, 0.4]}
    for source, v in values.items():
        for seed, x in enumerate(v):
            rows += [{"source": source, "policy": "random", "budget_pct": 5.0, "seed": seed, "step": 100,
                      "success_rate": x}]
    out = outcomes(rows, last_k=1)
    parts = {p["part"]: p["diff"] for p in decompose(out, ("logged", "own"), ("log", "fresh"), ("random",), (5.0,))
             if p["outcome"] == "final"}
    assert parts["actions"] + parts["states"] == pytest.approx(parts["total"])
    assert parts["total"] == pytest.approx((0.3 + 0.3 + 0.1) / 3)


def test_paired_difference_verdict_and_rank_agreement():
    d = paired({0: 0.9, 1: 0.8, 2: 0.85, 3: 0.95, 4: 0.9}, {0: 0.5, 1: 0.6, 2: 0.55, 3: 0.5, 4: 0.6, 9: 0.0})
    assert d["paired_seeds"] == 5 and d["diff_ci_low"] > 0 and verdict(d["diff_ci_low"], d["diff_ci_high"]) == "optimistic"
    assert verdict(-0.1, 0.1) == "agrees" and verdict(-0.3, -0.1) == "pessimistic"
    comp = [{"replay": "logged", "cubes": "log", "budget_pct": 5.0, "outcome": "final", "policy": p, "online": on,
             "replay_mean": re} for p, on, re in (("a", 0.9, 0.7), ("b", 0.8, 0.8), ("c", 0.7, 0.9))]
    (r,) = ranks(comp)
    assert r["kendall_tau"] == pytest.approx(-1.0) and not r["same_best"] and r["order_online"] == "a > b > c"


def test_bad_requests_are_one_line_errors(tiny_no_oracle_run, tmp_path):
    log = load_replay_log(tiny_no_oracle_run)
    with pytest.raises(ValidationError, match="unknown cubes"):
        ValidationPlan.for_log(tiny_no_oracle_run, log, ("random",), (5.0,), 2, ValidationSettings(cubes=("moon",)))
    with pytest.raises(ValidationError, match="cube seed"):
        ValidationPlan(log=str(tiny_no_oracle_run), log_run_id="x", log_cube_seed=0, policies=("random",),
                       budgets=(5.0,), seeds=(0, 1)).check(log)
    with pytest.raises(ValidationError, match="chain's attempt model"):  # an option with no effect is refused
        ValidationPlan.for_log(tiny_no_oracle_run, log, ("random",), (5.0,), 2,
                               ValidationSettings(replays=("logged",), attempt_draws=300))
    with pytest.raises(ValidationError, match="at least"):
        ValidationPlan.for_log(tiny_no_oracle_run, log, ("random",), (5.0,), 2, ValidationSettings(attempt_draws=3))
    chain = ValidationPlan.for_log(tiny_no_oracle_run, log, ("random",), (5.0,), 2,
                                   ValidationSettings(attempt_draws=300))
    assert [chain.frontier_plan(log, m).attempt_draws for m in chain.replays] == [300, 20_000]
    # The command in this process (its errors are the same; a process of its own costs ~7 s of imports a call).
    r = CliRunner().invoke(app, ["validate", "--log", str(V1_LOG), "--replay", "logged,own", "--out", str(tmp_path / "v")])
    assert r.exit_code == 2 and "pre-attempt state" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.output
    r = CliRunner().invoke(app, ["validate", "--log", str(tiny_no_oracle_run), "--policy", "hindsight",
                                 "--out", str(tmp_path / "w")])
    assert r.exit_code == 2 and "not causal" in r.stderr, r.output
    assert not (tmp_path / "v").exists() and not (tmp_path / "w").exists()


def test_a_frontier_carries_the_bias_its_validation_measured(validation, tmp_path):
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_frontier
    from sparq_replay.report.tables import frontier_tables
    from sparq_replay.validate.bias import attach_to_frontier

    log, plan, folder, result = validation
    fplan = FrontierPlan(plan.log, (20.0,), ("random", "always"), (0,), curve_points=1, eval_episodes=2)
    store = FrontierStore(tmp_path / "f", fplan, log)
    _, summary = run_frontier(store, LocalRunner(1))
    summary = attach_to_frontier(store, summary, folder)
    rows = {(r["policy"], r["budget_pct"]): r for r in summary.to_pylist()}
    (measured,) = [c for c in result.comparison if (c["replay"], c["cubes"], c["outcome"], c["policy"])
                   == ("logged", "log", "final", "random")]
    assert rows[("random", 20.0)]["validated_bias"] == measured["diff"]
    assert rows[("random", 20.0)]["validated_seeds"] == 2 and rows[("always", 20.0)]["validated_bias"] is None
    md = frontier_tables(summary).render("markdown")
    assert "Replay bias (validated)" in md and "(2 seeds)" in md
    assert pq.read_table(tmp_path / "f" / "summary.parquet").column("validated_bias").null_count == 1


def test_the_rank_correlation_of_the_trust_diagnostic_knows_its_answers():
    from sparq_replay.validate.trust import rank_correlation, trust_points

    up = rank_correlation([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.0, 0.05, 0.04, 0.2, 0.3, 0.31])
    assert up.rho == pytest.approx(0.9428571, abs=1e-6) and up.points == 6 and up.low <= up.rho <= up.high
    assert rank_correlation([1, 2, 3, 4], [4, 3, 2, 1]).rho == pytest.approx(-1.0)
    assert math.isnan(rank_correlation([1, 2], [1, 2]).rho) and math.isnan(rank_correlation([1, 1, 1], [1, 2, 3]).rho)
    assert rank_correlation([1, float("nan"), 3, 4], [1, 5, 3, 4]).points == 3
    comparison = [{"outcome": "final", "replay": "logged", "cubes": "log", "policy": "random", "budget_pct": 5.0,
                   "online": 0.7, "replay_mean": 0.73, "diff": 0.03, "diff_ci_low": -0.02, "diff_ci_high": 0.08,
                   "paired_seeds": 6},
                  {"outcome": "steady", "replay": "logged", "cubes": "log", "policy": "random", "budget_pct": 5.0,
                   "online": 0.7, "replay_mean": 0.9, "diff": 0.2, "diff_ci_low": 0.1, "diff_ci_high": 0.3,
                   "paired_seeds": 6}]
    cells = [{"policy": "random", "budget_pct": 5.0, "action_gap": g} for g in (0.2, 0.4)]
    (point,) = trust_points(comparison, cells, {"reward": "shaping"})
    assert point["action_gap"] == pytest.approx(0.3) and point["close"] and not point["shown_close"]
    assert point["reward"] == "shaping" and point["error"] == 0.03


def test_the_vectorised_bootstrap_is_spearmans_rho_resample_by_resample():
    import numpy as np
    from scipy.stats import spearmanr

    from sparq_replay.stats.correlation import _bootstrap_rhos

    rng = np.random.default_rng(1)
    for n in (4, 7, 16):
        x = rng.integers(0, 5, n).astype(float)  # ties in x and in y, as success shares have
        y = x + rng.integers(0, 3, n)
        index = rng.integers(0, n, (300, n))
        expected = [spearmanr(x[i], y[i]).statistic for i in index if np.ptp(x[i]) > 0 and np.ptp(y[i]) > 0]
        assert _bootstrap_rhos(x, y, index) == pytest.approx(expected, abs=1e-12)


def test_the_error_maps_rewards_are_the_quick_setup_but_for_the_reward():
    """The map's three rewards differ from quick.toml only in what they say (the reward; and 1,000 steps for the two
    that saturate at 3,000): learner, query table and teacher are the same."""
    from sparq_replay.config import load_campaign
    from sparq_replay.explain.scenarios import campaigns_dir

    quick = load_campaign(campaigns_dir() / "quick.toml")
    for name, env in (("fidelity_no_shaping.toml", dataclasses.replace(quick.env, shaping_scale=0.0)),
                      ("fidelity_aim_observed.toml", dataclasses.replace(quick.env, observe_aim=True))):
        c = load_campaign(campaigns_dir() / name)
        assert c.env == env and (c.learner, c.query, c.oracle) == (quick.learner, quick.query, quick.oracle), name
        assert (c.steps, c.eval.every, c.eval.episodes) == (1000, 250, quick.eval.episodes), name
