"""The gymnasium env joining the UR5 gripper and the cube task: one step is one pick attempt at (x, y).

Observation: the cube's (x, y), normalised onto [-1, 1]^2 by the workspace map of :mod:`sparq_replay.sim.task`;
with ``EnvConfig.observe_aim`` also the last aim point (same map) and the attempt index over ``max_attempts``.
Action: the tool-centre-point target (x, y) in [-1, 1]^2, mapped onto the same workspace.
An episode places a new cube and lasts until a success (terminated) or ``max_attempts`` attempts (truncated).
The cube of episode k is :func:`~sparq_replay.sim.task.spawn_position` (seed, k): whatever the learner does,
two runs with one seed see the same cubes in the same order.

:meth:`PickCubeEnv.attempt_from` simulates an action from a given state (e.g. :meth:`PickCubeEnv.state`) and leaves
the env's own state as it was: that is how the other branch is tried at every step without disturbing the
trajectory (``sim/branches.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.sim.bullet import ASSETS, Simulator
from sparq_replay.sim.robot import UR5Gripper
from sparq_replay.sim.task import (
    Z_ABOVE,
    Z_GRASP,
    CubeTask,
    attempt_reward,
    in_hard_strip,
    spawn_position,
    to_normalised,
    to_world,
)


@dataclass(frozen=True)
class AttemptOutcome:
    """The result of one pick attempt, executed or counterfactual."""

    obs: np.ndarray
    """Next observation (normalised cube x, y)."""
    reward: float
    """Environment reward r (success plus shaping)."""
    success: bool
    """The cube ended lifted and held (physics decides)."""
    dist: float
    """Horizontal distance tool centre point -> cube centre when the fingers closed (m)."""
    terminated: bool
    """Success ends the episode."""
    truncated: bool
    """The last allowed attempt failed."""
    aim: tuple[float, float]
    """Where the tool centre point closed (m): the next state's aim point."""
    cube_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The cube's resting pose (x, y, yaw) after the attempt: the next state's cube."""


def as_executed(action: np.ndarray) -> np.ndarray:
    """The action the env receives when SB3 executes ``action`` (stored in [-1, 1]): SB3 unscales it onto the
    action space, ``low + 0.5 * (a + 1) * (high - low)`` in float32, which can move its last bit."""
    low, high = np.float32(-1.0), np.float32(1.0)
    return low + (0.5 * (np.asarray(action, dtype=np.float32) + 1.0) * (high - low))


@dataclass(frozen=True)
class AttemptState:
    """Everything an attempt's outcome depends on besides its action (the log's pre-attempt columns)."""

    episode: int
    attempt: int
    """Attempts already made in the episode (the log's ``t``)."""
    cube_pose: tuple[float, float, float]
    """The committed cube pose (x, y, yaw) the attempt starts from."""
    aim: tuple[float, float]
    """Where the tool centre point last closed (the shaping potential's reference)."""
    target: int = -1
    """Which object the episode picks, for a task of many (the objects task's id); -1: the cube."""


class PickCubeEnv(gym.Env[np.ndarray, np.ndarray]):
    """UR5 cube picking in PyBullet (DIRECT mode, one simulator per env)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, gamma: float = 0.7, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> None:
        self.config = config or EnvConfig()
        self.gamma = gamma
        self.cube_seed = cube_seed
        """When set, the cube sequence is this seed's, whatever seed ``reset`` is given (SB3 reseeds its env with
        the learner's seed: this keeps the cubes apart from the learner)."""
        self.seed_value = seed if cube_seed is None else cube_seed
        self.stream = stream
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(5 if self.config.observe_aim else 2,),
                                                dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._build()
        home = self.robot.tcp_position()
        self.home = (home[0], home[1])
        self.episode = -1
        """Index of the current episode (-1 before the first reset)."""
        self.attempt = 0
        """Attempts made in the current episode."""
        self._aim = self.home
        self._cube_pose = (0.5, 0.0, 0.0)
        """The committed cube pose (x, y, yaw): at rest on the table between attempts."""
        self.rebuilt = 0
        """Attempts whose physics went non-finite, after each of which the simulator was built anew."""

    def _build(self) -> None:
        """A new simulator holding the scene: the table, the arm, the task's target."""
        self.sim = Simulator()
        self.sim.load_urdf("table", ASSETS / "table.urdf", fixed=True)
        self.robot = UR5Gripper(self.sim)
        self.task = self._make_target()
        # Every attempt starts from this snapshot (contact caches included) with the cube set at its committed
        # pose, so the state between attempts is (cube pose, aim point, attempt index): an attempt's outcome
        # depends on that state and its action only. Restoring is cheap; taking a snapshot per step is not
        # (2.7 ms, a third of an attempt), so a branch needs no snapshot at all.
        self._pristine = self.sim.save_state()

    # -- gymnasium API -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start the next episode (or episode ``options['episode']``; a cube at ``options['cube_xy']``)."""
        super().reset(seed=seed)
        options = options or {}
        if seed is not None:
            self.seed_value = seed if self.cube_seed is None else self.cube_seed
            self.episode = -1
        self.episode = int(options.get("episode", self.episode + 1))
        x, y = options.get("cube_xy") or self.spawn(self.episode)
        self._cube_pose = (float(x), float(y), 0.0)
        self._enter_episode()
        self._begin_attempt()
        self.attempt = 0
        self._aim = self.home
        return self._observe(), {"episode_index": self.episode}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Execute one pick attempt at ``action``."""
        out = self._attempt(action)
        self.attempt += 1
        self._aim = out.aim
        self._cube_pose = out.cube_pose
        info = {"dist": out.dist, "success": out.success, "episode_index": self.episode, "attempt": self.attempt - 1}
        return out.obs, out.reward, out.terminated, out.truncated, info

    def close(self) -> None:
        self.sim.close()

    def spawn(self, episode: int) -> tuple[float, float]:
        """Where the cube of ``episode`` appears (m): a function of the env's seed, the episode and the stream
        only. A task of other placements overrides it (docs/task.md)."""
        return spawn_position(self.seed_value, episode, self.stream, self.config.hard_fraction)

    # -- counterfactual branch -----------------------------------------------------------------------------
    def state(self) -> AttemptState:
        """The state the next attempt starts from."""
        return AttemptState(self.episode, self.attempt, self._cube_pose, self._aim)

    def attempt_from(self, state: AttemptState, action: np.ndarray) -> AttemptOutcome:
        """Simulate ``action`` from a given (e.g. logged) state; the env's own state is left as it was."""
        saved = self._committed()
        self._commit_state(state)
        try:
            return self._attempt(action)
        finally:
            self._commit(saved)

    def observe_state(self, state: AttemptState) -> np.ndarray:
        """What the learner sees before an attempt from ``state`` (as ``reset``/``step`` would return it)."""
        saved = self._committed()
        self._commit_state(state)
        try:
            return self._observe()
        finally:
            self._commit(saved)

    def attempt_shape(self, state: AttemptState) -> np.ndarray | None:
        """What the attempt model knows of the target's shape at ``state`` (None: one shape, the cube's)."""
        return None

    def episode_state(self, episode: int) -> AttemptState:
        """The state episode ``episode`` starts from, without physics: its target where it spawns, what the task
        draws with it (the objects task's object and yaw), the aim at the arm's home."""
        saved = self._committed()
        x, y = self.spawn(episode)
        self.episode, self.attempt, self._cube_pose, self._aim = episode, 0, (float(x), float(y), 0.0), self.home
        self._enter_episode()
        try:
            return self.state()
        finally:
            self._commit(saved)

    def cube_xy(self) -> tuple[float, float]:
        """Ground truth: the cube's committed (x, y) in metres (the oracle's privileged access)."""
        return (self._cube_pose[0], self._cube_pose[1])

    # -- internals -----------------------------------------------------------------------------------------
    def _make_target(self) -> CubeTask:
        """The body the task picks (a task of other targets returns its own, with the cube's methods)."""
        return CubeTask(self.sim)

    def _enter_episode(self) -> None:
        """What a new episode sets beside the cube's place (nothing for the cube)."""

    def _committed(self) -> tuple[Any, ...]:
        """The committed state, as :meth:`_commit` takes it back."""
        return (self.episode, self.attempt, self._cube_pose, self._aim)

    def _commit(self, saved: tuple[Any, ...]) -> None:
        self.episode, self.attempt, self._cube_pose, self._aim = saved

    def _commit_state(self, state: AttemptState) -> None:
        self.episode, self.attempt, self._cube_pose, self._aim = (state.episode, state.attempt, state.cube_pose,
                                                                  state.aim)

    def _observe(self) -> np.ndarray:
        return self._observe_at(*self.cube_xy(), self._aim, self.attempt)

    def _observe_at(self, x: float, y: float, aim: tuple[float, float], attempt: int) -> np.ndarray:
        """What the learner sees of a cube at (x, y): its position, plus the counter-scenarios' errors; with
        ``observe_aim``, also the aim point and attempt index of the state."""
        cfg = self.config
        if cfg.hard_fraction > 0 and in_hard_strip(y):
            y += cfg.hard_obs_shift
        if cfg.shift_episode >= 0 and (self.stream != 0 or self.episode >= cfg.shift_episode):
            y += cfg.shift_obs
        cube = to_normalised(x, y)
        if not cfg.observe_aim:
            return cube
        index = np.float32(min(attempt, cfg.max_attempts) / cfg.max_attempts)
        return np.concatenate([cube, to_normalised(*aim), [index]]).astype(np.float32)

    def _begin_attempt(self) -> None:
        self.task.forget_contacts()
        self.sim.restore_state(self._pristine)
        self.task.place(*self._cube_pose)

    def _attempt(self, action: np.ndarray) -> AttemptOutcome:
        self._begin_attempt()
        before = self.cube_xy()
        x, y = to_world(action)
        grasp = self.robot.pick(x, y, Z_GRASP, Z_ABOVE, self.config.phase_steps)
        aim = (grasp.tcp_at_grasp[0], grasp.tcp_at_grasp[1])
        success = self.task.lifted_and_held(self.robot.body, self.robot.finger_links)
        pose = self.task.resting_pose()
        if not all(map(math.isfinite, (*aim, *pose))):
            success, aim, pose = self._blown_up(aim, before)
        after = (pose[0], pose[1])
        reward, truncated = attempt_reward(success, (self._aim, before), (aim, after), self.attempt,
                                           self.config.shaping_scale, self.gamma, self.config.max_attempts)
        return AttemptOutcome(
            obs=self._observe_at(*after, aim, self.attempt + 1), reward=reward, success=success,
            dist=math.dist(aim, before),
            terminated=success, truncated=truncated, aim=aim, cube_pose=pose,
        )

    def _blown_up(self, aim: tuple[float, float],
                  before: tuple[float, float]) -> tuple[bool, tuple[float, float], tuple[float, float, float]]:
        """An attempt whose physics went non-finite (seen on the objects task, from an object whose mesh file is
        all NaN, now left out; never on the cube): it failed and left the target where it was (its aim the tool's
        if that is finite, else the state's), a function of the state and the action as every outcome is. Non-
        finite values stay in a simulator past ``restoreState`` (every later attempt of that simulator went wrong:
        docs/results/task-objects.md), so the simulator is built anew."""
        self.sim.close()
        self._build()
        self.rebuilt += 1
        aim = aim if all(map(math.isfinite, aim)) else self._aim
        return False, aim, (*before, self._cube_pose[2])


#: The task's gymnasium id: ``gymnasium.make(ENV_ID)`` after ``import sparq_replay`` (which registers it), or
#: ``gymnasium.make("sparq_replay:sparq_replay/CubePick-v0")`` from anywhere.
ENV_ID = "sparq_replay/CubePick-v0"


def make_cube_pick(campaign: str | None = None, env: dict[str, Any] | EnvConfig | None = None, seed: int = 0,
                   cube_seed: int | None = None, gamma: float | None = None) -> PickCubeEnv:
    """The cube-picking env as ``gymnasium.make`` built it up to 0.5 (datasets exported then name it): the env
    table of a campaign (a shipped name such as 'quick', or a TOML path) and/or an ``env`` table's fields over it
    (e.g. ``{"observe_aim": True}``); ``gamma`` is the learner's, which the distance shaping uses (default: the
    campaign's). Any task's env: :func:`sparq_replay.sim.tasks.make_task_env`, :data:`ENV_ID`'s entry point."""
    config, discount = env_table(campaign, env, gamma)
    if config.task != "cube":
        raise ValueError(f"make_cube_pick builds the cube's env, not task {config.task!r}: use "
                         "sparq_replay.sim.tasks.make_task_env")
    return PickCubeEnv(config, discount, seed=seed, cube_seed=cube_seed)


def env_table(campaign: str | None, env: dict[str, Any] | EnvConfig | None,
              gamma: float | None) -> tuple[EnvConfig, float]:
    """The env table of a campaign (a shipped name or a TOML path; default: the defaults) with ``env``'s fields
    over it, checked as the campaign's, and the discount (``gamma``, else the campaign learner's)."""
    import dataclasses

    from sparq_replay.config import CampaignConfig, from_dict, load_campaign, to_dict

    base = load_campaign(campaign) if campaign else CampaignConfig()
    config = base.env
    if isinstance(env, EnvConfig):
        config = env
    elif env:
        config = from_dict(EnvConfig, {**to_dict(config), **env}, "env")
        dataclasses.replace(base, env=config).validate()  # the campaign's checks, on the new env table
    return config, base.learner.gamma if gamma is None else gamma
