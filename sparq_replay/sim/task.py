"""The cube-picking task: where cubes appear, what a pick attempt earns, and when it succeeded.

Success is decided by physics: after the lift, the cube's centre must be at least :data:`LIFT_HEIGHT` above its
resting height *and* touch both fingers. Distance never decides success.

Reward of one attempt (one env step), with potential-based shaping (Ng et al. 1999)::

    r_t = 1{success_t} + gamma * Phi(s_{t+1}) - Phi(s_t),   Phi(s) = -kappa * || p(s) - c(s) ||

where ``p(s)`` is the (x, y) where the tool centre point last closed its fingers (the rest pose's point before
the first attempt of an episode), ``c(s)`` the cube's (x, y), ``kappa`` = ``shaping_scale`` (1/m) and
``gamma`` the learner's discount. ``Phi`` is 0 in the terminal (success) state, as the shaping theorem requires.
"""

from __future__ import annotations

import math

import numpy as np

from sparq_replay.sim.bullet import ASSETS, Simulator

CUBE_SIZE = 0.05
CUBE_REST_Z = CUBE_SIZE / 2
#: How far the cube's centre must rise above its resting height for a success (m).
LIFT_HEIGHT = 0.05
#: Tool-centre-point target space: action (-1, -1) -> (X_MIN, Y_MIN), (1, 1) -> (X_MAX, Y_MAX) (m).
X_MIN, X_MAX = 0.30, 0.70
Y_MIN, Y_MAX = -0.20, 0.20
#: Where new cubes appear (m): the workspace less a 5 cm margin.
SPAWN_X = (0.35, 0.65)
SPAWN_Y = (-0.15, 0.15)
#: Height of the tool centre point when the fingers close, and of approach and lift (m).
Z_GRASP = 0.02
Z_ABOVE = 0.15


def to_world(action: np.ndarray) -> tuple[float, float]:
    """Map a normalised action in [-1, 1]^2 onto the workspace (m)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return (X_MIN + (a[0] + 1.0) / 2.0 * (X_MAX - X_MIN), Y_MIN + (a[1] + 1.0) / 2.0 * (Y_MAX - Y_MIN))


def to_normalised(x: float, y: float) -> np.ndarray:
    """Map a workspace point (m) into [-1, 1]^2, clipped (a cube pushed off the workspace reads as its edge)."""
    nx = 2.0 * (x - X_MIN) / (X_MAX - X_MIN) - 1.0
    ny = 2.0 * (y - Y_MIN) / (Y_MAX - Y_MIN) - 1.0
    return np.clip(np.array([nx, ny], dtype=np.float32), -1.0, 1.0)


#: Counter-scenario (a)'s hard strip along the far edge of the spawn area (m).
HARD_Y = (0.11, 0.15)


def spawn_position(seed: int, episode: int, stream: int = 0, hard_fraction: float = 0.0) -> tuple[float, float]:
    """The cube's (x, y) for ``episode`` of a run seeded ``seed``: a function of (seed, episode, stream) only.

    ``stream`` keeps sets apart: 0 is training, 1 the held-out evaluation set. With ``hard_fraction`` > 0 that
    share of cubes is moved into the hard strip (the draws for the usual position come first, so a zero
    fraction gives the usual cubes).
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, episode, stream]))
    x, y = float(rng.uniform(*SPAWN_X)), float(rng.uniform(*SPAWN_Y))
    if hard_fraction > 0 and rng.random() < hard_fraction:
        y = float(rng.uniform(*HARD_Y))
    return (x, y)


def in_hard_strip(y: float) -> bool:
    """Whether a cube at ``y`` lies in the hard strip."""
    return HARD_Y[0] <= y <= HARD_Y[1]


class CubeTask:
    """The cube, its placement, the reward and the success test."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.body = sim.load_urdf("cube", ASSETS / "cube.urdf", position=(0.5, 0.0, CUBE_REST_Z))
        sim.client.changeDynamics(self.body, -1, lateralFriction=1.0)

    def forget_contacts(self) -> None:
        """Drop the cube's cached contact manifolds. ``restoreState`` does not reset them, and the solver warm-
        starts from them, so without this an attempt's outcome carried a trace (in the 7th digit) of the
        attempts before it; with it an attempt is a function of its state and action only (tests/test_state.py).
        Collision filtering off, one collision pass (its pairs and their manifolds go), then Bullet's default
        filter of a dynamic body back on."""
        c = self.sim.client
        c.setCollisionFilterGroupMask(self.body, -1, 0, 0)
        c.performCollisionDetection()
        c.setCollisionFilterGroupMask(self.body, -1, 1, -1)

    def place(self, x: float, y: float, yaw: float = 0.0) -> None:
        """Put the cube at rest on the table at (x, y) with the given yaw."""
        c = self.sim.client
        c.resetBasePositionAndOrientation(self.body, (x, y, CUBE_REST_Z), c.getQuaternionFromEuler((0.0, 0.0, yaw)))
        c.resetBaseVelocity(self.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def resting_pose(self) -> tuple[float, float, float]:
        """Where the cube comes to rest from here: its (x, y) and yaw (the next attempt sets it down there)."""
        (x, y, _), orn = self.sim.client.getBasePositionAndOrientation(self.body)
        yaw = self.sim.client.getEulerFromQuaternion(orn)[2]
        return (float(x), float(y), float(yaw))

    def position(self) -> tuple[float, float, float]:
        """The cube's centre (m)."""
        return tuple(float(v) for v in self.sim.client.getBasePositionAndOrientation(self.body)[0])  # type: ignore[return-value]

    def lifted_and_held(self, robot_body: int, finger_links: tuple[int, ...]) -> bool:
        """The physical success test: raised by LIFT_HEIGHT and touching every finger."""
        if self.position()[2] < CUBE_REST_Z + LIFT_HEIGHT:
            return False
        c = self.sim.client
        return all(len(c.getContactPoints(robot_body, self.body, link, -1)) > 0 for link in finger_links)


def potential(aim: tuple[float, float], cube: tuple[float, float], scale: float) -> float:
    """Phi(s) = -scale * horizontal distance between the last aim point and the cube."""
    return -scale * math.dist(aim, cube)


def attempt_reward(success: bool, before: tuple[tuple[float, float], tuple[float, float]],
                   after: tuple[tuple[float, float], tuple[float, float]], attempt: int, shaping_scale: float,
                   gamma: float, max_attempts: int) -> tuple[float, bool]:
    """One attempt's reward and truncation: the one place they are computed, by the env and by every replay world
    that stands in for it (so that a chain in physics is the online run by construction).

    ``before`` and ``after`` are (aim point, cube position) before the attempt and after it; the reward is success
    plus the potential-based shaping ``gamma * Phi(after) - Phi(before)`` (Phi(after) = 0 on success: the episode
    ends), and the episode is truncated when a failed attempt was its last."""
    phi_now = potential(*before, shaping_scale)
    phi_next = 0.0 if success else potential(*after, shaping_scale)
    return float(success) + gamma * phi_next - phi_now, (not success) and attempt + 1 >= max_attempts
