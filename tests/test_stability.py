"""Scenario (e): the aim point observed. The env's observation, the replay's refusal, and the online finding."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sparq_replay.config import EnvConfig
from sparq_replay.log.reader import open_run
from sparq_replay.sim.env import AttemptState, PickCubeEnv
from sparq_replay.sim.task import to_normalised
from tests.conftest import tiny_config


def test_the_paper_reward_depends_on_what_the_learner_does_not_see():
    """From one cube, two states that differ only in the last aim point: the paper's learner sees the same
    observation and gets different rewards for the same action; with observe_aim the observations differ too,
    and carry the aim point and the attempt index."""
    action = np.array([0.1, 0.2], dtype=np.float32)
    rewards, observations = {}, {}
    for observe in (False, True):
        env = PickCubeEnv(EnvConfig(observe_aim=observe))
        env.reset(seed=0)
        cube = (*env.cube_xy(), 0.0)
        states = [AttemptState(0, 1, cube, env.home), AttemptState(0, 1, cube, (cube[0] + 0.05, cube[1]))]
        rewards[observe] = [env.attempt_from(s, action).reward for s in states]
        observations[observe] = []
        for s in states:
            env.episode, env.attempt, env._cube_pose, env._aim = s.episode, s.attempt, s.cube_pose, s.aim
            observations[observe].append(env._observe())
        assert env.observation_space.shape == ((5,) if observe else (2,))
        env.close()
    assert abs(rewards[False][0] - rewards[False][1]) > 0.1  # the hidden reference moves the reward
    assert rewards[False] == rewards[True]  # the variant changes what is seen, not the reward
    assert np.array_equal(observations[False][0], observations[False][1])
    seen = observations[True][1]
    assert seen.shape == (5,) and not np.array_equal(observations[True][0], seen)
    assert np.allclose(seen[2:4], to_normalised(cube[0] + 0.05, cube[1])) and seen[4] == pytest.approx(0.2)


def test_an_episode_reports_the_attempt_index_and_the_last_aim():
    env = PickCubeEnv(EnvConfig(observe_aim=True, max_attempts=5))
    obs, _ = env.reset(seed=3)
    assert obs[4] == 0.0 and np.allclose(obs[2:4], to_normalised(*env.home))
    far = np.array([-1.0, -1.0], dtype=np.float32)  # a corner far from any spawned cube: never a success
    for k in range(1, 4):
        obs, _, terminated, _, _ = env.step(far)
        assert not terminated and obs[4] == pytest.approx(k / 5) and np.allclose(obs[2:4], to_normalised(*env._aim))
    env.close()


def test_a_log_of_the_variant_replays_its_own_run_exactly(tmp_path):
    """A scenario (e) log (the learner observes the aim point and attempt index, which the log's observation
    columns do not hold): the replay rebuilds the 5-number observations from the logged state, and the cell of
    the log's own policy and seed, proposing for itself (``own``), is the logged run: the same evaluation."""
    from sparq_replay.log.reader import open_run
    from sparq_replay.online.collect import collect_run
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.walk import run_cell

    config = tiny_config(steps=150, env=dataclasses.replace(tiny_config().env, observe_aim=True),
                         eval=dataclasses.replace(tiny_config().eval, every=150, episodes=3))
    manifest = collect_run(tmp_path, config, "no_oracle", 0)
    run_dir = tmp_path / manifest.run_id
    log = load_replay_log(run_dir)
    assert log.obs.shape == (150, 5) and log.learner.next_obs.shape == (150, 5)
    steps = open_run(run_dir).read("steps").sort_by("step").to_pylist()
    assert all(log.obs[i, 4] == np.float32(min(r["t"], 5) / 5) for i, r in enumerate(steps))
    result, _ = run_cell(CellSpec("no_oracle", 0.0, 0, str(run_dir), curve_points=1, eval_episodes=3, replay="own"),
                         log)
    (online,) = open_run(run_dir).read("evals").to_pylist()
    (replayed,) = result.curve
    for key in ("success_rate", "mean_return", "final_dist_median", "first_attempt_success"):
        assert replayed[key] == online[key], key


@pytest.mark.slow  # ~40 s of 8 online runs; the variant's log and replay stay in the default suite (above)
def test_the_online_finding_measures_its_runs(tmp_path):
    """Both arms online on 2 seeds (random and always, 80 steps): the arms differ only in observe_aim, and every
    number of the finding is recomputed here from the runs' own files; a second call trains nothing."""
    from sparq_replay.cluster.pool import LocalPool
    from sparq_replay.explain.stability import plan_runs, stability_finding
    from sparq_replay.stats.intervals import mean_ci

    base = tiny_config(steps=80, learner=dataclasses.replace(tiny_config().learner, learning_starts=30),
                       eval=dataclasses.replace(tiny_config().eval, every=40, episodes=2))
    policies, seeds = ("random", "always"), (1, 2)
    pool = LocalPool(2)  # kept for the second call: its workers are not spawned again
    finding = stability_finding(base, tmp_path, 10.0, seeds, pool, policies=policies)
    runs = plan_runs(base, tmp_path, 10.0, seeds, policies)
    assert len(runs) == 8
    drops: dict[tuple[str, str], list[float]] = {}
    for run in runs:
        handle = open_run(run.run_dir, require_complete=True)
        assert handle.manifest.config["env"]["observe_aim"] == (run.arm == "aim observed")
        values = [e["success_rate"] for e in sorted(handle.read("evals").to_pylist(), key=lambda e: e["step"])]
        drops.setdefault((run.arm, run.policy), []).append(max(values) - values[-1])
        queried = handle.read("steps").column("queried").to_pylist()
        assert sum(queried) <= 8  # 10 % of 80 steps
    for (arm, policy), values in drops.items():
        assert finding.numbers["arms"][arm][policy]["drop"] == pytest.approx(list(mean_ci(values)), nan_ok=True)
    assert "final_minus_random" in finding.numbers["arms"]["paper"]["always"]
    assert set(finding.numbers["variant_minus_paper"]) == set(policies)
    assert "Random's parity" in finding.sentence
    mtimes = {r.run_dir: (r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs}
    again = stability_finding(base, tmp_path, 10.0, seeds, pool, policies=policies)
    pool.close()
    assert json.dumps(again.numbers, sort_keys=True) == json.dumps(finding.numbers, sort_keys=True)
    assert mtimes == {r.run_dir: (r.run_dir / "manifest.json").stat().st_mtime_ns for r in runs}


def test_scenario_e_is_the_quick_setup_with_the_aim_observed():
    from sparq_replay.config import load_campaign
    from sparq_replay.explain.scenarios import campaigns_dir
    from sparq_replay.explain.stability import CAMPAIGN

    quick, e = load_campaign(campaigns_dir() / "quick.toml"), load_campaign(campaigns_dir() / CAMPAIGN)
    assert e.env == dataclasses.replace(quick.env, observe_aim=True)
    assert (e.steps, e.learner, e.eval, e.oracle) == (quick.steps, quick.learner, quick.eval, quick.oracle)
