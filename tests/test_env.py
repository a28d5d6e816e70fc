"""The task: gymnasium compliance, the oracle, physics-decided success, determinism, exact branches."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sparq_replay.config import EvalConfig
from sparq_replay.sim.env import PickCubeEnv
from sparq_replay.sim.evaluate import Evaluator
from sparq_replay.sim.oracle import GroundTruth, ScriptedOracle
from sparq_replay.sim.task import CUBE_REST_Z, LIFT_HEIGHT, spawn_position


@pytest.fixture(scope="module")
def env():
    e = PickCubeEnv(seed=0)
    yield e
    e.close()


def test_check_env(env):
    check_env(env, skip_render_check=True)


def test_perfect_oracle_picks_held_out_cubes():
    ev = Evaluator(PickCubeEnv().config, EvalConfig(episodes=100), gamma=0.9)
    oracle = ScriptedOracle()
    result = ev.evaluate(lambda obs: oracle.answer(GroundTruth(ev.env.cube_xy())))
    ev.close()
    assert result.success_rate >= 0.99
    assert result.first_attempt_success >= 0.99


def test_random_actions_mostly_fail(env):
    rng = np.random.default_rng(3)
    env.reset(seed=5)
    wins = 0
    for _ in range(100):
        env.reset()
        _, _, _, _, info = env.step(rng.uniform(-1, 1, 2))
        wins += info["success"]
    assert wins <= 10


def test_success_means_lifted_and_held(env):
    env.reset(seed=1)
    _, _, terminated, _, info = env.step(ScriptedOracle().answer(GroundTruth(env.cube_xy())))
    assert terminated and info["success"]
    assert env.task.position()[2] >= CUBE_REST_Z + LIFT_HEIGHT
    assert env.task.lifted_and_held(env.robot.body, env.robot.finger_links)


def test_cubes_depend_on_seed_and_episode_only():
    assert spawn_position(3, 7) == spawn_position(3, 7)
    assert spawn_position(3, 7) != spawn_position(3, 8)
    assert spawn_position(3, 7) != spawn_position(4, 7)
    assert spawn_position(3, 7, stream=1) != spawn_position(3, 7)


def _trajectory(branch: bool, steps: int = 30) -> list[tuple[bytes, float, float]]:
    env = PickCubeEnv(seed=3)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    oracle = ScriptedOracle()
    out = []
    for _ in range(steps):
        # Near the cube, so that grasps, pushes and misses all occur.
        action = oracle.answer(GroundTruth(env.cube_xy())) + rng.normal(0, 0.15, 2)
        if branch:
            env.attempt_from(env.state(), rng.uniform(-1, 1, 2))
        else:
            rng.uniform(-1, 1, 2)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs.tobytes(), reward, info["dist"]))
        if terminated or truncated:
            env.reset()
    env.close()
    return out


def test_same_seed_same_trajectory_and_branch_leaves_it_unchanged():
    plain = _trajectory(branch=False)
    assert plain == _trajectory(branch=False)
    assert plain == _trajectory(branch=True)


def test_gymnasium_builds_the_task_and_both_env_checkers_pass():
    import warnings

    import gymnasium as gym
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    import sparq_replay
    from sparq_replay.sim.env import ENV_ID

    assert sparq_replay.ENV_ID == ENV_ID  # the light package and the env module name one id
    env = gym.make(sparq_replay.ENV_ID, campaign="quick")
    assert env.spec is not None and env.spec.id == "sparq_replay/CubePick-v0"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker's warning fails the test
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    aim = gym.make("sparq_replay:sparq_replay/CubePick-v0", env={"observe_aim": True})  # from anywhere
    assert aim.observation_space.shape == (5,)
    obs, _ = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    assert (obs == again).all()
    env.close()
    aim.close()
    from sparq_replay.config import ConfigError

    with pytest.raises(ConfigError, match="unknown key"):
        gym.make(sparq_replay.ENV_ID, env={"no_such_field": 1})
