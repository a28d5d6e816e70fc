"""The diverse-objects task (issue 53): its split, its state (an attempt is a function of its state and action,
whatever objects were loaded before), and collect and the logged replay on it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import sparq_replay
from sparq_replay.cli import app
from sparq_replay.config import EnvConfig
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.walk import run_cell
from sparq_replay.sim.env import AttemptState, as_executed
from sparq_replay.sim.objects import object_for, object_ids
from sparq_replay.sim.task import to_normalised
from sparq_replay.sim.tasks import make_env

from .conftest import TINY_TOML, one_logged_random_cell, tiny_config

runner = CliRunner()
OBJECTS = EnvConfig(task="objects")


def test_training_and_held_out_objects_are_the_benchmarks_split_and_fixed_by_the_seed():
    train, held_out = set(object_ids(0)), set(object_ids(1))
    assert len(train) == 899 and len(held_out) == 100 and not train & held_out and 168 not in train  # its mesh is NaN
    assert all(i % 10 == 0 for i in held_out)
    assert [object_for(3, k, 0) for k in range(5)] == [object_for(3, k, 0) for k in range(5)]
    assert len({object_for(3, k, 0)[0] for k in range(50)}) > 40  # many objects, not one


def _outcome(out) -> tuple:
    return (out.obs.tobytes(), out.reward, out.success, out.dist, out.aim, out.cube_pose)


def test_an_attempt_is_a_function_of_its_state_and_action_whatever_was_loaded_before():
    """A state of episode 3 simulated in an env that walked episodes 0-3 and in a fresh one (other objects, or
    none, loaded before), then again after another episode's object: the same outcome, bit for bit."""
    walked, fresh = make_env(OBJECTS, 0.7, seed=5), make_env(OBJECTS, 0.7, seed=99)
    try:
        for k in range(4):
            walked.reset()
            walked.step(np.array([0.3 * k - 0.4, 0.1], dtype=np.float32))
        state = walked.state()
        assert state.target == object_for(5, 3, 0)[0]
        action = np.array([0.05, -0.1], dtype=np.float32)
        first = _outcome(walked.attempt_from(state, action))
        assert _outcome(fresh.attempt_from(state, action)) == first
        fresh.reset(options={"episode": 7})
        fresh.step(action)
        assert _outcome(fresh.attempt_from(state, action)) == first
        assert walked.state() == state  # the env's own state left as it was
    finally:
        walked.close()
        fresh.close()


@pytest.mark.slow  # 25 s: the objects task is experimental; its state test above runs in every suite
def test_collect_and_the_logged_replay_on_the_objects_task(tmp_path):
    runs = tmp_path / "runs"
    collected = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--task", "objects", "--steps", "120",
                                    "--runs", str(runs), "--inline-branch"], env={"COLUMNS": "200"})
    assert collected.exit_code == 0, collected.output
    (run_dir,) = [p for p in runs.iterdir() if p.is_dir()]
    log = sparq_replay.open_run(run_dir, require_complete=True)
    assert log.manifest.config["env"]["task"] == "objects"
    steps = log.read("steps").to_pydict()
    assert not any(np.isnan(steps["oracle_reward"]))  # the oracle's branch simulated at every step
    chain = runner.invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--n-seeds", "1",
                                "--out", str(tmp_path / "chain"), "--jobs", "1", "--attempt-draws", "300"])
    assert chain.exit_code == 0, chain.output
    own = runner.invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--n-seeds", "1", "--jobs", "1",
                              "--out", str(tmp_path / "own"), "--replay", "own"])
    assert own.exit_code == 0, own.output  # the logged state is whole: its object follows from seed and episode
    row = one_logged_random_cell(run_dir, tmp_path / "frontier")
    assert 0 < row["queries_used"] and 0 <= row["success_rate"] <= 1



BLOWN = AttemptState(1609, 0, (0.367336547192052, -0.086603708565728, -3.140652433409658),
                     (0.349384605884552, 0.10926730185747147), 168)
"""Episode 1,609 of seed 0's training objects as they were drawn before object 168 (its mesh all NaN) was left out:
the oracle's attempt at it sends PyBullet's solver to NaN (docs/results/task-objects.md). The state is still a
state an env takes, so it tests the guard every task has."""


def test_an_attempt_whose_physics_goes_non_finite_fails_in_place_and_the_simulator_is_built_anew():
    """The long-run defect's mechanism: a NaN stays in a simulator past restoreState and every later attempt there
    went wrong.
    The blown-up attempt is a failure that leaves the object where it was, and the env's next attempt is the one a
    new env makes, bit for bit."""
    env, fresh = make_env(OBJECTS, 0.7, seed=0), make_env(OBJECTS, 0.7, seed=0)
    try:
        aim = to_normalised(*BLOWN.cube_pose[:2])
        out = env.attempt_from(BLOWN, as_executed(aim))
        assert env.rebuilt == 1 and not out.success and not out.terminated
        assert out.cube_pose == BLOWN.cube_pose and all(map(math.isfinite, out.aim))
        assert _outcome(env.attempt_from(BLOWN, as_executed(aim))) == _outcome(out)  # the same state and action: the same outcome
        nxt = dataclasses.replace(BLOWN, episode=1610, cube_pose=(0.55, -0.09, -1.27), target=101)
        assert _outcome(env.attempt_from(nxt, as_executed(aim))) == _outcome(fresh.attempt_from(nxt, as_executed(aim)))
        assert fresh.rebuilt == 0
    finally:
        env.close()
        fresh.close()


@pytest.fixture(scope="module")
def objects_chain(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny no_oracle log of the objects task, and the online run of random at 30 % of another learner seed on
    the log's objects, as ``frontier --online`` makes it."""
    from sparq_replay.config import cube_seed_of
    from sparq_replay.online.collect import collect_run
    from sparq_replay.online.runs import online_config
    from sparq_replay.querying.tuning import query_config_for

    out = tmp_path_factory.mktemp("objects-chain")
    tiny = tiny_config()
    base = tiny_config(steps=120, env=dataclasses.replace(tiny.env, task="objects"),
                       learner=dataclasses.replace(tiny.learner, learning_starts=40),
                       eval=dataclasses.replace(tiny.eval, every=60, episodes=2))
    config = dataclasses.replace(base, query=query_config_for(base.query, 0.0))
    log_dir = out / collect_run(out, config, "no_oracle", 3).run_id
    run = online_config(config, config.steps, cube_seed_of(config, 3), 30.0, "random", 5)
    return log_dir, out / "online" / collect_run(out / "online", run, "random", 5).run_id


def _objects_spec(log_dir: Path, replay: str) -> CellSpec:
    log = load_replay_log(log_dir)
    return CellSpec("random", 30.0, 5, str(log_dir), curve_points=log.steps // log.config.eval.every,
                    eval_episodes=log.config.eval.episodes, replay=replay, attempt_draws=300)


def test_a_physics_chain_is_the_online_run_on_the_objects_task(objects_chain):
    """As for the cube (tests/test_chain.py): with PyBullet standing in for the attempt model, a chain cell walks
    its own episodes on the log's objects and is the online run, every query and every evaluation."""
    log_dir, online = objects_chain
    result, _ = run_cell(_objects_spec(log_dir, "chain-physics"))
    run = sparq_replay.open_run(online, require_complete=True)
    steps = run.read("steps").sort_by("step").to_pydict()
    queried = [i for i, q in enumerate(steps["queried"]) if q]
    assert queried and result.queries == queried
    evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
    assert [(c["step"], c["success_rate"], c["mean_return"], c["first_attempt_success"]) for c in result.curve] == [
        (e["step"], e["success_rate"], e["mean_return"], e["first_attempt_success"]) for e in evals]
    assert result.row["episodes"] == run.read("episodes").num_rows


def test_the_objects_draws_straddle_the_grasp_boundary_at_the_tasks_own_physics(tmp_path, monkeypatch):
    """The attempt model's design (aimed with spread, and anywhere) gives successes and failures both, at the
    task's own physics (the tiny campaign's shortened phases barely ever succeed, so this draws its own)."""
    monkeypatch.setenv("SPARQ_CACHE", str(tmp_path / "cache"))
    from sparq_replay.attempts.draws import physics_draws

    draws = physics_draws(OBJECTS, 300)
    assert draws.shape is not None and draws.shape.shape == (300, 5)
    assert 0.1 < draws.success.mean() < 0.9


def test_a_chain_cell_on_the_objects_task_walks_on_its_own_attempt_model(objects_chain, tmp_path, monkeypatch):
    """The model chain on the objects task: fitted on this task's draws (an object and its footprint each), its
    cell trained and scored, its trust figure counted; the draws hold their objects."""
    from sparq_replay.attempts.draws import physics_draws

    monkeypatch.setenv("SPARQ_CACHE", str(tmp_path / "cache"))
    log_dir, _ = objects_chain
    draws = physics_draws(load_replay_log(log_dir).config.env, 300)  # the cell's own model: drawn once
    assert draws.target is not None and draws.shape is not None and draws.shape.shape == (300, 5)
    assert set(draws.target.tolist()) <= set(object_ids(0)) and len(set(draws.target.tolist())) > 200
    result, _ = run_cell(_objects_spec(log_dir, "chain"))
    assert result.row["model_attempts"] > 0 and 0 <= result.row["success_rate"] <= 1


def test_the_labelling_picture_draws_the_states_object_where_it_lies():
    """The page's picture of an objects state: the state's object (its visual mesh), its pixels spanning the box
    the picture maps the object's footprint onto (its extents about its centroid at the state's yaw), within a few
    pixels (as tests/test_label.py checks the cube's place)."""
    from sparq_replay.label.picture import Renderer
    from sparq_replay.sim.objects import footprint

    renderer = Renderer(task="objects")
    try:
        for target, pose in ((101, (0.50, 0.05, 0.3)), (7, (0.42, -0.12, -2.0))):
            _, seg = renderer.render(AttemptState(0, 0, pose, (0.5, 0.0), target))
            rows, cols = np.nonzero(renderer.cube_mask(seg))
            assert renderer.task.object_id == target and len(rows) > 30
            x_min, x_max, y_min, y_max, _ = footprint(target, pose[2])
            corners = [renderer.picture.to_pixel(pose[0] + dx, pose[1] + dy) for dx in (x_min, x_max)
                       for dy in (y_min, y_max)]
            (c0, r0), (c1, r1) = np.min(corners, axis=0), np.max(corners, axis=0)
            assert np.allclose([cols.min(), cols.max() + 1, rows.min(), rows.max() + 1], [c0, c1, r0, r1], atol=4)
        assert len(renderer.png(AttemptState(0, 1, (0.5, 0.0, 0.0), (0.52, 0.01), 101))) > 1000
    finally:
        renderer.close()


def test_an_objects_log_exports_to_minari_and_its_env_is_recovered(objects_chain, tmp_path, monkeypatch):
    """``export --minari`` on the objects task: its own dataset name, the log's steps read back, and
    ``recover_environment`` building the objects env (the env spec carries the log's env table, task included)."""
    import warnings

    import minari

    from sparq_replay.sim.objects_env import PickObjectEnv

    log_dir, _ = objects_chain
    done = runner.invoke(app, ["export", "--minari", str(log_dir), "--out", str(tmp_path)], env={"COLUMNS": "300"})
    assert done.exit_code == 0, done.output
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = minari.load_dataset(f"sparq_replay/ObjectsPick/{log_dir.name}-v0")
        assert ds.total_steps == sparq_replay.open_run(log_dir).manifest.steps_done
        env = ds.recover_environment()
    try:
        assert isinstance(env.unwrapped, PickObjectEnv)
        obs, _ = env.reset(seed=0)
        assert obs.shape == (2,) and env.unwrapped.object_id() in object_ids(0)
    finally:
        env.close()


def test_relabel_with_the_oracles_answers_reproduces_an_objects_logs_teacher_branch(objects_chain, tmp_path):
    """A logged state of the objects task is whole (its object follows from the log's cube seed and episode): the
    scripted oracle's logged answers, relabelled as a person's, simulate again to the log's teacher branch, bit
    for bit."""
    import shutil

    from sparq_replay.label.answers import AnswerTable
    from sparq_replay.label.relabel import relabel

    log_dir = tmp_path / "log"
    shutil.copytree(objects_chain[0], log_dir)
    log = load_replay_log(log_dir)
    table = AnswerTable(log_dir)
    for i in range(log.steps):
        table.append({"step": i, "kind": "answer", "abstained": False, "ax": float(log.oracle.action[i, 0]),
                      "ay": float(log.oracle.action[i, 1]), "who": "oracle", "seconds": 0.0})
    out = tmp_path / "relabelled"
    relabel(log_dir, out)

    def oracle(d: Path) -> dict:
        steps = load_replay_log(d).run.read("steps").sort_by("step")
        return {c: steps.column(c).to_pylist() for c in steps.column_names if c.startswith("oracle_")}

    assert oracle(out) == oracle(log_dir)


def test_explain_refuses_the_cubes_counter_scenarios_and_sweep_on_an_objects_log(objects_chain, tmp_path):
    log_dir, _ = objects_chain
    for option in (["--scenarios", "a"], ["--sweep", "rarity"]):
        r = runner.invoke(app, ["explain", "--log", str(log_dir), *option, "--out", str(tmp_path / "out")])
        assert r.exit_code == 2 and "variants of the cube task" in r.output and "'objects' log" in r.output
    assert not (tmp_path / "out").exists()
