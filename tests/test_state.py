"""The log's pre-attempt state (schema 2), the cube seed apart from the learner's, sparse ground-truth runs,
and version-1 logs still read."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from sparq_replay.log.reader import LogError, open_run
from sparq_replay.online.collect import CollectOptions, RunExistsError, collect_run
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.sim.env import PickCubeEnv, as_executed

from .conftest import DATA, tiny_config

V1_LOG = DATA / "v1-log" / "tiny-no_oracle-s0"
"""A 60-step no_oracle run written by sparq-replay at commit 808877d (schema version 1), kept as it was."""


def test_every_logged_branch_is_simulated_again_from_the_logged_state(tiny_run):
    """Simulated again in isolation from its logged state, every branch gives the logged outcome bit for bit:
    an attempt is a function of its pre-attempt state and action only (``CubeTask.forget_contacts``)."""
    log = load_replay_log(tiny_run)
    assert log.has_state
    env = PickCubeEnv(log.config.env, gamma=log.config.learner.gamma)
    checked, which = 0, log.run.read("steps").column("executed").to_pylist()
    for i in range(log.steps):
        executed = log.oracle if which[i] == "oracle" else log.learner
        for branch, present in ((log.learner, True), (log.oracle, not log.abstained[i])):
            if not present:
                continue
            out = env.attempt_from(log.state(i), as_executed(branch.action[i]))
            # The executed reward passed through SB3's float32 vec-env buffer; the other branch's is logged in full.
            reward = np.float32(out.reward) if branch is executed else out.reward
            assert (reward, out.success, out.dist, out.terminated, out.truncated) == (
                branch.reward[i], branch.success[i], branch.dist[i], branch.terminated[i], branch.truncated[i]), i
            assert np.array_equal(out.obs.astype(np.float32), branch.next_obs[i]), i
            checked += 1
    env.close()
    assert checked == 2 * log.steps


def test_cube_seed_sets_the_cubes_apart_from_the_learner(tmp_path, tiny_no_oracle_run):
    base = load_replay_log(tiny_no_oracle_run)  # learner seed 0, cubes of seed 0
    cfg = dataclasses.replace(tiny_config(), cube_seed=0, steps=120)
    other = load_replay_log(tmp_path / collect_run(tmp_path, cfg, "no_oracle", 3).run_id)
    first = other.t == 0  # the first cube of every episode: the cube sequence itself
    same = base.cube_pose[: other.steps][base.t[: other.steps] == 0]
    assert np.array_equal(other.cube_pose[first][:2, :2], same[:2, :2])
    assert not np.array_equal(other.learner.action[:50], base.learner.action[:50])  # another learner seed


def test_a_sparse_run_logs_the_executed_branch_only_and_is_not_replayable(tmp_path):
    cfg = dataclasses.replace(tiny_config(), steps=60, log=dataclasses.replace(tiny_config().log, dense=False))
    run_dir = tmp_path / collect_run(tmp_path, cfg, "random", 0).run_id
    steps = open_run(run_dir).read("steps").to_pylist()
    for row in steps:
        other = "learner" if row["executed"] == "oracle" else "oracle"
        assert row[f"{other}_success"] is None and np.isnan(row[f"{other}_reward"])
        assert not np.isnan(row[f"{row['executed']}_reward"]) and not np.isnan(row[f"{other}_ax"])
    with pytest.raises(LogError, match="not a dense log"):
        load_replay_log(run_dir)


def test_a_version_1_log_is_read_with_its_missing_state_as_nulls(tmp_path):
    run = open_run(V1_LOG)
    assert run.manifest.schema_version == 1
    steps = run.read("steps")
    assert steps.num_rows == 60 and steps.column("cube_yaw").null_count == 60
    log = load_replay_log(V1_LOG)
    assert not log.has_state and np.isfinite(log.learner.reward).all()
    copy = tmp_path / "runs" / V1_LOG.name
    shutil.copytree(V1_LOG, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["status"] = "interrupted"
    (copy / "manifest.json").write_text(json.dumps(manifest))
    cfg = tiny_config(**{"steps": manifest["steps_target"]})
    cfg = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, episodes=2))
    with pytest.raises(RunExistsError, match="schema version 1"):
        collect_run(tmp_path / "runs", cfg, "no_oracle", 0, CollectOptions(resume=True))
