"""The diverse-objects task (issue 53): its split, its state (an attempt is a function of its state and action,
whatever objects were loaded before), and collect and the logged replay on it."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import sparq_replay
from sparq_replay.cli import app
from sparq_replay.config import EnvConfig
from sparq_replay.sim.objects import object_for, object_ids
from sparq_replay.sim.tasks import make_env

from .conftest import TINY_TOML, one_logged_random_cell

runner = CliRunner()
OBJECTS = EnvConfig(task="objects")


def test_training_and_held_out_objects_are_the_benchmarks_split_and_fixed_by_the_seed():
    train, held_out = set(object_ids(0)), set(object_ids(1))
    assert len(train) == 900 and len(held_out) == 100 and not train & held_out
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
    refused = runner.invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--n-seeds", "1",
                                  "--out", str(tmp_path / "chain"), "--jobs", "1"])
    assert refused.exit_code == 2 and "no attempt model" in refused.output
    own = runner.invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--n-seeds", "1", "--jobs", "1",
                              "--out", str(tmp_path / "own"), "--replay", "own"])
    assert own.exit_code == 2 and "cannot simulate it again" in own.output
    row = one_logged_random_cell(run_dir, tmp_path / "frontier")
    assert 0 < row["queries_used"] and 0 <= row["success_rate"] <= 1



def test_past_its_measured_limit_the_env_refuses_in_one_line(monkeypatch):
    """docs/results/task-objects.md: attempts went wrong after some 1,600 episodes in one process; the env stops
    at SAFE_LOADS objects rather than write a wrong log."""
    from sparq_replay.errors import SparqError
    from sparq_replay.sim import objects_env

    monkeypatch.setattr(objects_env, "_LOADS", [objects_env.SAFE_LOADS - 1])
    env = make_env(OBJECTS, 0.7, seed=1)
    try:
        env.reset()  # the last object it may load
        with pytest.raises(SparqError, match="loaded 1500 objects in this process"):
            env.reset()
    finally:
        env.close()
