"""The task seam (issue 53): the cube behind it unchanged, a wrong name refused with the list, and a user's own
task, written against the public surface alone, loaded by ``module:Class``, collected and replayed."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

import sparq_replay
from sparq_replay.cli import app

from .conftest import TINY_TOML, one_logged_random_cell

runner = CliRunner()

#: A toy task: the cube, but every cube appears in a 4 cm strip along the workspace's near edge (a placement
#: rule of its own, and nothing else changed), so its log must show cubes there and nowhere else.
USER = '''
import numpy as np
import sparq_replay as sr


class NearEdgeEnv(sr.PickCubeEnv):
    def spawn(self, episode):
        rng = np.random.default_rng(np.random.SeedSequence([self.seed_value, episode, self.stream, 53]))
        return (float(rng.uniform(0.35, 0.65)), float(rng.uniform(-0.15, -0.11)))


class NearEdge:
    name = "near-edge"
    summary = "the cube, always in a 4 cm strip along the near edge"
    attempt_model = False

    def make_env(self, config, gamma, seed=0, stream=0, cube_seed=None):
        return NearEdgeEnv(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)
'''


@pytest.fixture()
def user_task(tmp_path, monkeypatch):
    (tmp_path / "toy_task.py").write_text(textwrap.dedent(USER))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "toy_task:NearEdge"
    sys.modules.pop("toy_task", None)


def test_the_cube_is_the_default_task_and_builds_the_same_env():
    env = sparq_replay.make_env(sparq_replay.EnvConfig(), 0.7, seed=3)
    ref = sparq_replay.PickCubeEnv(sparq_replay.EnvConfig(), gamma=0.7, seed=3)
    try:
        assert type(env) is type(ref) and sparq_replay.EnvConfig().task == "cube"
        for _ in range(3):
            a, b = env.reset()[0], ref.reset()[0]
            assert np.array_equal(a, b)
            step = np.array([0.1, -0.2], dtype=np.float32)
            (obs_a, *rest_a), (obs_b, *rest_b) = env.step(step)[:4], ref.step(step)[:4]
            assert np.array_equal(obs_a, obs_b) and rest_a == rest_b
    finally:
        env.close()
        ref.close()
    assert sparq_replay.tasks()[0].name == "cube"


def test_a_task_named_wrong_exits_2_with_the_list_of_tasks(tmp_path):
    r = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--task", "cbue", "--runs", str(tmp_path)])
    assert r.exit_code == 2 and "unknown task 'cbue' (known: cube" in r.output
    assert not list(tmp_path.iterdir())  # nothing made
    r = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--task", "os:path", "--runs", str(tmp_path)])
    assert r.exit_code == 2 and "'os:path' is not a task" in r.output
    listed = runner.invoke(app, ["tasks"], env={"COLUMNS": "200"})
    assert listed.exit_code == 0 and "cube" in listed.output and "the paper's task" in listed.output


def test_a_users_task_by_module_class_is_collected_and_replayed(user_task, tmp_path):
    runs = tmp_path / "runs"
    collected = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--task", user_task, "--steps", "120",
                                    "--runs", str(runs), "--inline-branch"], env={"COLUMNS": "200"})
    assert collected.exit_code == 0, collected.output
    (run_dir,) = [p for p in runs.iterdir() if p.is_dir()]
    assert "task-toy_task_NearEdge" in run_dir.name  # the run's id names the task it was collected on
    log = sparq_replay.open_run(run_dir, require_complete=True)
    assert log.manifest.config["env"]["task"] == user_task
    steps = log.read("steps").to_pydict()
    spawned = [y for y, t in zip(steps["cube_y"], steps["t"], strict=True) if t == 0]  # each episode's first state
    assert spawned and all(-0.15 <= y <= -0.11 for y in spawned)  # the toy's placements, every one

    refused = runner.invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--n-seeds", "1",
                                  "--out", str(tmp_path / "chain"), "--jobs", "1"])
    assert refused.exit_code == 2 and "no attempt model" in refused.output and "--replay logged" in refused.output
    row = one_logged_random_cell(run_dir, tmp_path / "frontier")
    assert row["policy"] == "random" and 0 < row["queries_used"]
