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


def test_the_arm_without_its_visual_meshes_moves_bit_for_bit_as_the_full_model():
    """The env loads the UR5 without its ``<visual>`` elements (parsing their meshes was most of an env's start).
    60 attempts at the shipped grasp phase, near the cube so that picks succeed and fail, each from the env's
    pristine snapshot as ``PickCubeEnv`` makes them: every link's pose and velocity, every joint and the cube
    after each attempt are the full model's, bit for bit."""
    from sparq_replay.config import EnvConfig
    from sparq_replay.sim.bullet import ASSETS, Simulator
    from sparq_replay.sim.robot import UR5Gripper
    from sparq_replay.sim.task import Z_ABOVE, Z_GRASP, CubeTask

    def world(visuals: bool) -> tuple[Simulator, UR5Gripper, CubeTask, int]:
        sim = Simulator()
        sim.load_urdf("table", ASSETS / "table.urdf", fixed=True)
        robot, task = UR5Gripper(sim, visuals=visuals), CubeTask(sim)
        return sim, robot, task, sim.save_state()

    def after_attempt(w: tuple[Simulator, UR5Gripper, CubeTask, int], cube: tuple[float, float], aim: np.ndarray,
                      phase_steps: int) -> tuple:
        sim, robot, task, pristine = w
        task.forget_contacts()
        sim.restore_state(pristine)
        task.place(*cube)
        robot.pick(float(aim[0]), float(aim[1]), Z_GRASP, Z_ABOVE, phase_steps)
        c = sim.client
        links = c.getLinkStates(robot.body, list(range(c.getNumJoints(robot.body))), computeLinkVelocity=1,
                                computeForwardKinematics=1)
        joints = c.getJointStates(robot.body, list(range(c.getNumJoints(robot.body))))
        return (links, joints, c.getBasePositionAndOrientation(task.body), c.getBaseVelocity(task.body),
                task.lifted_and_held(robot.body, robot.finger_links))

    full, lean = world(True), world(False)
    phase_steps = EnvConfig().phase_steps
    rng = np.random.default_rng(5)
    successes = 0
    try:
        for episode in range(60):
            cube = spawn_position(5, episode, 0, 0.0)
            aim = np.asarray(cube) + rng.uniform(-0.03, 0.03, 2)
            a, b = after_attempt(full, cube, aim, phase_steps), after_attempt(lean, cube, aim, phase_steps)
            assert a == b, episode  # tuples of floats: equal means every bit
            successes += a[-1]
    finally:
        full[0].close()
        lean[0].close()
    assert 0 < successes < 60, successes
