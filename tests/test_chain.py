"""The chain replay (issue 43): with PyBullet standing in for the attempt model, a chain cell *is* the online run of
its policy, budget, seed and cubes — every queried step and every evaluation, digit for digit — so whatever error
remains in ``chain`` is the model's. Then the model chain: reproducible from its seed, independent of the cells it
walks with; and the attempt model itself: cached by its physics, fitted, sampled from a seeded generator."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sparq_replay.config import EnvConfig, cube_seed_of
from sparq_replay.log.reader import open_run
from sparq_replay.querying.tuning import query_config_for
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.terms import FrontierError
from sparq_replay.replay.walk import run_cell, walk_cells
from tests.conftest import tiny_config

BUDGET = 30.0
LOG_SEED = 3
CELL_SEED = 5
DRAWS = 300


@pytest.fixture(autouse=True)
def own_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """The attempt model's draws cached in this module's folder, not the user's."""
    monkeypatch.setenv("SPARQ_CACHE", str(tmp_path_factory.getbasetemp() / "chain-cache"))


@pytest.fixture(scope="module")
def chain_world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Path]]:
    """A tiny no_oracle log (learning, queries and two evaluations all happen), and the online runs of three
    policies at 30 % with another learner seed on the log's cubes, as ``frontier --online`` makes them."""
    from sparq_replay.online.collect import collect_run
    from sparq_replay.online.runs import online_config

    out = tmp_path_factory.mktemp("chain")
    tiny = tiny_config()
    base = tiny_config(steps=160, learner=dataclasses.replace(tiny.learner, learning_starts=60),
                       eval=dataclasses.replace(tiny.eval, every=80, episodes=3))
    config = dataclasses.replace(base, query=query_config_for(base.query, 0.0))
    log_dir = out / collect_run(out, config, "no_oracle", LOG_SEED).run_id
    cubes = cube_seed_of(config, LOG_SEED)
    online = {}
    for policy in ("random", "always", "sparq"):
        run = online_config(config, config.steps, cubes, BUDGET, policy, CELL_SEED)
        online[policy] = out / "online" / collect_run(out / "online", run, policy, CELL_SEED).run_id
    return log_dir, online


def _spec(log_dir: Path, policy: str, replay: str, seed: int = CELL_SEED) -> CellSpec:
    log = load_replay_log(log_dir)
    return CellSpec(policy, BUDGET, seed, str(log_dir), curve_points=log.steps // log.config.eval.every,
                    eval_episodes=log.config.eval.episodes, replay=replay, attempt_draws=DRAWS)


@pytest.mark.parametrize("policy", ["random", "always", "sparq"])
def test_a_physics_chain_is_the_online_run(chain_world, policy):
    log_dir, online = chain_world
    result, _ = run_cell(_spec(log_dir, policy, "chain-physics"))
    run = open_run(online[policy], require_complete=True)
    steps = run.read("steps").sort_by("step").to_pydict()
    evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
    queried = [i for i, q in enumerate(steps["queried"]) if q]
    assert queried and result.queries == queried
    assert [c["step"] for c in result.curve] == [e["step"] for e in evals]
    for c, e in zip(result.curve, evals, strict=True):
        for key in ("success_rate", "mean_return", "final_dist_median", "first_attempt_success"):
            assert c[key] == e[key], (policy, c["step"], key)
    assert result.row["episodes"] == run.read("episodes").num_rows  # the episodes it ended
    success = np.where(np.asarray(steps["executed"]) == "oracle", steps["oracle_success"], steps["learner_success"])
    assert result.row["stream_successes"] == int(np.sum(success))


def test_the_logged_replay_is_not_the_online_run(chain_world):
    """The control: the same cell replayed along the log misses its online run, because it walks the log's
    trajectory: its episodes end where the log's do (or earlier, where a queried success ends one), not where its
    own online run's did."""
    log_dir, online = chain_world
    result, _ = run_cell(_spec(log_dir, "sparq", "logged"))
    run = open_run(online["sparq"])
    evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
    assert [c["mean_return"] for c in result.curve] != [e["mean_return"] for e in evals]
    logged_episodes = open_run(log_dir).read("episodes").num_rows
    assert logged_episodes <= result.row["episodes"] != run.read("episodes").num_rows


def test_a_model_chain_is_reproducible_and_independent_of_its_walk(chain_world):
    log_dir, _ = chain_world
    alone, _ = run_cell(_spec(log_dir, "sparq", "chain"))
    again, _ = run_cell(_spec(log_dir, "sparq", "chain"))
    together, _ = walk_cells([_spec(log_dir, "random", "chain", seed=1), _spec(log_dir, "sparq", "chain")])
    for other in (again, together[1]):
        assert other.queries == alone.queries and other.curve == alone.curve
        assert {k: v for k, v in other.row.items() if k != "wall_time"} == {
            k: v for k, v in alone.row.items() if k != "wall_time"}


def test_a_chain_refuses_a_policy_that_reads_the_log(chain_world):
    log_dir, _ = chain_world
    with pytest.raises(FrontierError, match="hindsight"):
        run_cell(_spec(log_dir, "hindsight", "chain"))


def test_the_attempt_model_is_cached_by_its_physics_and_sampled_from_a_seed(tmp_path):
    from sparq_replay.attempts.draws import physics_draws, physics_key
    from sparq_replay.attempts.measure import measure
    from sparq_replay.attempts.model import AttemptModel

    env = EnvConfig(phase_steps=15)
    assert physics_key(env) == physics_key(dataclasses.replace(env, shaping_scale=0.0, observe_aim=True))
    assert physics_key(env) != physics_key(EnvConfig(phase_steps=30))
    draws = physics_draws(env, DRAWS, seed=0, folder=tmp_path)
    (cached,) = tmp_path.glob("*.npz")  # beside it, its record (bytes, checksum)
    assert cached.name.startswith(physics_key(env)) and cached.with_name(cached.name + ".json").exists()
    again = physics_draws(env, DRAWS, seed=0, folder=tmp_path)  # read back, not simulated
    assert all(np.array_equal(getattr(draws, f.name), getattr(again, f.name)) for f in dataclasses.fields(draws))
    model = AttemptModel(draws)
    held_out = physics_draws(env, 200, seed=1, folder=tmp_path)
    a = model.sample(held_out.cube, held_out.action, np.random.default_rng(0))
    b = model.sample(held_out.cube, held_out.action, np.random.default_rng(0))
    assert np.array_equal(a.success, b.success) and np.array_equal(a.rest, b.rest)
    accuracy = measure(model, held_out)
    assert accuracy.tcp_error_mm_mean < 2.0  # the closing point: a smooth function of the action
    assert accuracy.majority_accuracy > 0.8 and 0.0 <= accuracy.brier < 0.2


def test_a_physics_chain_is_the_online_run_with_a_noisy_teacher_too(tmp_path):
    """A teacher that adds noise, makes mistakes and abstains draws from its own generators at every step, online
    and in a chain alike (both ask it at every step, seeded by the learner seed): the chain still is the run."""
    from sparq_replay.config import OracleConfig
    from sparq_replay.online.collect import collect_run
    from sparq_replay.online.runs import online_config

    tiny = tiny_config()
    base = tiny_config(steps=120, learner=dataclasses.replace(tiny.learner, learning_starts=40),
                       eval=dataclasses.replace(tiny.eval, every=60, episodes=2),
                       oracle=OracleConfig(noise_std=0.1, mistake_rate=0.2, abstain_rate=0.2))
    config = dataclasses.replace(base, query=query_config_for(base.query, 0.0))
    log_dir = tmp_path / collect_run(tmp_path, config, "no_oracle", LOG_SEED).run_id
    run_config = online_config(config, config.steps, cube_seed_of(config, LOG_SEED), 50.0, "always", CELL_SEED)
    online = tmp_path / "online" / collect_run(tmp_path / "online", run_config, "always", CELL_SEED).run_id
    spec = dataclasses.replace(_spec(log_dir, "always", "chain-physics"), budget_pct=50.0)
    result, _ = run_cell(spec)
    run = open_run(online, require_complete=True)
    steps = run.read("steps").sort_by("step").to_pydict()
    assert any(steps["oracle_abstained"]), "the teacher must abstain somewhere for the test to say anything"
    assert result.queries == [i for i, q in enumerate(steps["queried"]) if q]
    evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
    assert [(c["success_rate"], c["mean_return"]) for c in result.curve] == [(e["success_rate"], e["mean_return"])
                                                                             for e in evals]


def test_the_logs_own_attempts_and_the_model_command(chain_world):
    from typer.testing import CliRunner

    from sparq_replay.cli import app
    from sparq_replay.replay.stream import logged_attempts

    log_dir, _ = chain_world
    log = load_replay_log(log_dir)
    attempts = logged_attempts(log, "learner")
    assert len(attempts) == log.steps and np.array_equal(attempts.success, log.learner.success)
    continues = np.isfinite(attempts.tcp).all(axis=1)
    assert continues.any() and not continues[-1]  # known where the next step continues the episode
    assert np.array_equal(attempts.tcp[:-1][continues[:-1]], log.aim[1:][continues[:-1]])
    result = CliRunner().invoke(app, ["model", "-c", str(Path(__file__).parent / "data" / "tiny.toml"), "--draws",
                                      str(DRAWS), "--held-out", "60", "--log", str(log_dir), "-j", "1", "-f", "json"],
                                env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    assert '"branch": "learner"' in result.output and '"phase_steps": 15' in result.output
    bad = CliRunner().invoke(app, ["model", "-c", "quick", "--draws", "3"])
    assert bad.exit_code == 2 and "draws" in bad.output


def test_a_chain_frontier_makes_its_draws_once_on_the_pool_then_walks(chain_world, tmp_path):
    from sparq_replay.attempts.draws import cache_root, physics_key
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_frontier
    from sparq_replay.replay.runner import LocalRunner

    log_dir, _ = chain_world
    log = load_replay_log(log_dir)
    plan = FrontierPlan(str(log_dir), (BUDGET,), ("random", "sparq"), (1, 2), curve_points=1, eval_episodes=2,
                        replay="chain", attempt_draws=DRAWS + 1)
    cached = cache_root() / f"{physics_key(log.config.env)}-n{DRAWS + 1}-s0.npz"
    assert not cached.exists()
    frontier, summary = run_frontier(FrontierStore(tmp_path / "frontier", plan, log), LocalRunner(2))
    assert cached.exists() and frontier.num_rows == 4 and summary.num_rows == 2
    assert plan.settings()["attempt_draws"] == DRAWS + 1
    assert "attempt_draws" not in dataclasses.replace(plan, replay="logged").settings()


def test_a_chain_frontier_says_which_attempt_model_its_numbers_rest_on_and_how_good_it_is(chain_world):
    """What `frontier --replay chain` and `validate --replay chain` print under their tables: the attempt model of
    the log's physics, the draws it was fitted on, and its accuracy on held-out physics draws."""
    from sparq_replay.replay.chain import attempt_model_accuracy
    from sparq_replay.report.attempts import chain_model_note

    log_dir, _ = chain_world
    measured = attempt_model_accuracy(load_replay_log(log_dir), DRAWS, held_out=200)
    assert measured.accuracy.fitted == DRAWS and measured.accuracy.held_out == 200
    said = chain_model_note(measured)
    assert measured.key in said and f"fitted on {DRAWS:,} physics draws" in said and "On 200 held-out" in said
    assert f"{100 * measured.accuracy.sampled_accuracy:.1f} %" in said and "not online runs" in said


def test_the_models_batched_rows_are_each_rows_own_sample_bit_for_bit(tmp_path):
    """A chain walk asks the model once a step for all its cells (``sample_rows``): each row is what ``sample``
    gives it alone with its own generator, to the last bit, whatever the batch (so a cell's result does not depend
    on its walk)."""
    from sparq_replay.attempts.draws import draw_inputs, physics_draws
    from sparq_replay.attempts.model import AttemptModel

    model = AttemptModel(physics_draws(EnvConfig(phase_steps=15), DRAWS, seed=0, folder=tmp_path))
    cube, action = draw_inputs(2_000, seed=7)
    for rows in (slice(0, 1), slice(0, 16), slice(0, 2_000)):
        c, a = cube[rows], action[rows]
        batch = model.sample_rows(c, a, [np.random.default_rng([i, 3]) for i in range(len(c))])
        for i in range(len(c)):
            one = model.sample(c[i:i + 1], a[i:i + 1], np.random.default_rng([i, 3]))
            for name in ("success", "tcp", "rest", "probability"):
                assert getattr(one, name)[0].tobytes() == getattr(batch, name)[i].tobytes(), (rows, i, name)
