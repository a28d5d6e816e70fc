"""The branch worker: counterfactual attempts simulated by a second process equal the in-process ones, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np

from sparq_replay.online.collect import CollectOptions, collect_run
from sparq_replay.sim.branches import BranchWorker, InlineBranches
from sparq_replay.sim.env import PickCubeEnv, as_executed

from .conftest import tables_without_wall_time, tiny_config


def test_the_worker_answers_300_attempts_exactly_as_the_env_in_this_process():
    """300 steps of a real episode stream (random actions, so every part of the workspace and every attempt
    index occur): each step's counterfactual, an independent random action from the same state, asked of both."""
    config = tiny_config().env  # the tests' physics (a shorter grasp phase): what is compared is the same either way
    env = PickCubeEnv(config, gamma=0.7, seed=3, cube_seed=3)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    inline, worker = InlineBranches(PickCubeEnv(config, gamma=0.7)), BranchWorker(config, 0.7)
    here, there = [], []
    try:
        for _ in range(300):
            state, other = env.state(), as_executed(rng.uniform(-1, 1, 2).astype(np.float32))
            inline.submit(state, other)
            worker.submit(state, other)
            here.append(inline.next())
            _, _, term, trunc, _ = env.step(as_executed(rng.uniform(-1, 1, 2).astype(np.float32)))
            if term or trunc:
                env.reset()
        there = [worker.next() for _ in range(300)]
    finally:
        worker.close()
        inline.env.close()
        env.close()
    assert sum(o.success for o in here) > 0 and len({s for s in (o.truncated for o in here)}) == 2
    for a, b in zip(here, there, strict=True):
        assert np.array_equal(a.obs, b.obs) and a.obs.dtype == b.obs.dtype
        assert dataclasses.replace(a, obs=None) == dataclasses.replace(b, obs=None)  # every float bit for bit


def test_a_run_collected_with_the_worker_is_the_run_collected_without(tiny_run, tmp_path):
    manifest = collect_run(tmp_path, tiny_config(), "random", 0, CollectOptions(branch_worker=True))
    assert manifest.status == "complete"
    assert tables_without_wall_time(tmp_path / manifest.run_id) == tables_without_wall_time(tiny_run)
