"""The diverse-objects task: the same UR5 and gripper pick one object per episode from PyBullet's 1,000
procedurally generated objects (``pybullet_data/random_urdfs``, the set of ``pybullet_envs``' diverse-object
grasping env and of Quillen et al. 2018).

* **Objects.** Training episodes draw from the 900 whose id does not end in 0, held-out evaluation from the 100
  that do (the benchmark's own split), without the one whose mesh file is all NaN (168: :func:`broken`). Episode
  k's object and its yaw are a function of (seed, k, stream) only, as the cube's position is; its (x, y) is the
  cube's spawn point. Each is built from its collision mesh at
  :data:`SCALE` of its file's size (at 1 the objects span 10-21 cm, wider than the gripper opens, 9 cm; at 0.4 they
  span 4-8 cm), with its file's mass (0.1 kg) and friction (1.0) and no visual shape (:class:`Bodies`).
* **State.** As the cube's: the object's (x, y) and yaw where it rests, the aim point and the attempt index. The
  (x, y) is the object's centroid (the mean of its mesh's vertices) and the yaw its turn about the vertical from
  its resting orientation, the orientation it settles in from a drop (measured once per object, in a simulator of
  its own, so it is a function of the object alone). Between attempts the object is set down in that orientation
  at its (x, y, yaw), as the cube is set down flat: an attempt's outcome is a function of its state and action.
* **Oracle.** Scripted from the geometry: it aims at the centroid (``cube_xy``). It does not turn the gripper
  (the action is the cube's (x, y)), so an object long across the gripper's closing line, or one whose centroid
  is not where it can be held, defeats it: the oracle is not always right, and its success rate is measured
  (docs/results/task-objects.md).
* **Success.** The physics test of the cube: the centroid raised by ``LIFT_HEIGHT`` and touching both fingers.

* **Blow-ups.** An attempt whose physics goes non-finite (object 168's NaN mesh did, before it was left out) fails
  in place and the env builds its simulator anew (``PickCubeEnv._blown_up``): a NaN outlives ``restoreState``.

The chain replay's attempt model is fitted on this task's own physics draws (a training object each, its footprint
among the model's inputs: :func:`footprint`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sparq_replay.sim.bullet import ASSETS, Simulator
from sparq_replay.sim.task import LIFT_HEIGHT

SCALE = 0.4
"""The objects' scale (their files' meshes at 1 are wider than the gripper opens)."""
SETTLE_STEPS = 480
"""Physics steps (2 s) an object is given to settle from its drop, once per object."""
DROP_Z = 0.1


def objects_root() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "random_urdfs"


@functools.cache
def broken() -> tuple[int, ...]:
    """The objects whose mesh is not finite: in pybullet_data of PyBullet 3.2.7, object 168's 35 vertices are all
    NaN (built, it falls through the table and sends the solver to NaN: docs/results/task-objects.md). Left out
    of both streams."""
    return tuple(i for i in range(1000) if not np.isfinite(_vertices(i)).all())


def object_ids(stream: int) -> tuple[int, ...]:
    """The objects of a stream: training (0) those whose id does not end in 0, held-out (1) those that do (the
    benchmark's split), without the :func:`broken` ones (so 899 and 100 in PyBullet 3.2.7)."""
    return tuple(i for i in range(1000) if (i % 10 == 0) == (stream == 1) and i not in broken())


def object_for(seed: int, episode: int, stream: int) -> tuple[int, float]:
    """Episode ``episode``'s object and yaw (rad) for a run seeded ``seed``: a function of (seed, episode, stream)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, episode, stream, 1000]))
    ids = object_ids(stream)
    return ids[int(rng.integers(len(ids)))], float(rng.uniform(-math.pi, math.pi))


def _mesh(object_id: int) -> Path:
    return objects_root() / f"{object_id:03d}" / f"{object_id:03d}.obj"


def _vertices(object_id: int) -> np.ndarray:
    """The object's mesh vertices as its file has them, [v, 3] (unscaled)."""
    return np.array([[float(t) for t in line.split()[1:4]] for line in _mesh(object_id).read_text().splitlines()
                     if line.startswith("v ")])


MESH_SCALE = 0.015
"""The meshes' scale in their URDF files (each object is built at MESH_SCALE * SCALE)."""
MASS = 0.1
"""Each object's mass in its URDF file (kg)."""
OBJECT_COLOUR = (0.85, 0.45, 0.15, 1.0)
"""The picture's colour of an object (its files' own visual meshes are not loaded)."""


class Bodies:
    """Objects built in one simulator from their collision meshes, each mesh's collision shape made once and used
    again (``removeBody`` frees no shape: made anew per episode, they would pile up). An object is its collision
    shape only, with its file's mass and friction and no visual shape (nothing draws it), and, as every body in
    the tool, sleeping switched off so that restores stay exact. None of this cures the long-run defect measured
    on docs/results/task-objects.md (the env's limit of objects a process guards against it)."""

    def __init__(self, sim: Simulator, visual: bool = False) -> None:
        self.sim = sim
        self.visual = visual
        """Give each body a visual shape too (the labelling page's picture draws it; physics never reads it)."""
        self.shapes: dict[int, tuple[int, int]] = {}

    def build(self, object_id: int) -> int:
        """A new body of ``object_id`` above the table, at rest orientation unknown (it is dropped there)."""
        c = self.sim.client
        if object_id not in self.shapes:
            scale = [MESH_SCALE * SCALE] * 3
            self.shapes[object_id] = (
                c.createCollisionShape(c.GEOM_MESH, fileName=str(_mesh(object_id)), meshScale=scale),
                c.createVisualShape(c.GEOM_MESH, fileName=str(_mesh(object_id)), meshScale=scale,
                                    rgbaColor=OBJECT_COLOUR) if self.visual else -1)
        collision, visual = self.shapes[object_id]
        body = c.createMultiBody(baseMass=MASS, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
                                 basePosition=(0.5, 0.0, DROP_Z))
        c.changeDynamics(body, -1, lateralFriction=1.0, rollingFriction=0.0,
                         activationState=c.ACTIVATION_STATE_DISABLE_SLEEPING)  # as every body: restores stay exact
        return body


@dataclass(frozen=True)
class Rest:
    """How an object rests: its base's height and orientation after settling, and its centroid in its own frame."""

    z: float
    orientation: tuple[float, float, float, float]
    centroid: tuple[float, float, float]
    """The mean of its mesh's vertices, in the base's frame (m)."""
    height: float
    """Its centroid's height when resting (m)."""


@functools.cache
def rest_of(object_id: int) -> Rest:
    """How ``object_id`` rests, measured once per process in a new simulator of its own, closed after (so: a
    function of the object alone, whatever else the process simulated)."""
    centroid = (_vertices(object_id) * MESH_SCALE * SCALE).mean(axis=0)
    with Simulator() as sim:
        sim.load_urdf("table", ASSETS / "table.urdf", fixed=True)
        body = Bodies(sim).build(object_id)
        sim.step(SETTLE_STEPS)
        (_, _, z), orn = sim.client.getBasePositionAndOrientation(body)
        rot = np.array(sim.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return Rest(float(z), tuple(float(v) for v in orn), tuple(float(v) for v in centroid),  # type: ignore[arg-type]
                float(z + (rot @ centroid)[2]))


@functools.cache
def _rested_vertices(object_id: int) -> np.ndarray:
    """The object's mesh vertices resting (its rest orientation), about its centroid, [v, 3] (m)."""
    rest = rest_of(object_id)
    verts = _vertices(object_id) * MESH_SCALE * SCALE
    rot = _matrix(np.array(rest.orientation))
    return (verts - np.array(rest.centroid)) @ rot.T


FOOTPRINT = ("x_min", "x_max", "y_min", "y_max", "top")
"""The fields of :func:`footprint`."""


def footprint(object_id: int, yaw: float) -> np.ndarray:
    """What the attempt model knows of an object's shape where it rests turned by ``yaw``: its extents along the
    world's x and y about its centroid and the height of its top over its centroid (m), [5]. The gripper closes
    along y at a fixed height, so these say whether its fingers can straddle the object there."""
    v = _rested_vertices(object_id)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]
    return np.array([x.min(), x.max(), y.min(), y.max(), v[:, 2].max()])


def _yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def _matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w), as PyBullet's getMatrixFromQuaternion."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a * b (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


class ObjectTarget:
    """The object of the current episode in one simulator: loaded when its episode starts, placed, judged."""

    def __init__(self, sim: Simulator, visual: bool = False) -> None:
        self.sim = sim
        self.bodies = Bodies(sim, visual)
        self.object_id = -1
        self.body = -1

    def unload(self) -> None:
        """Take the current object out of the scene (if there is one)."""
        if self.body >= 0:
            self.sim.client.removeBody(self.body)
            self.body = -1

    def load(self, object_id: int) -> None:
        """Put ``object_id`` in the scene, empty of objects (the caller restores its snapshot around it)."""
        self.body = self.bodies.build(object_id)
        self.object_id = object_id

    def forget_contacts(self) -> None:
        """As the cube's: drop the object's cached contact manifolds before an attempt."""
        c = self.sim.client
        c.setCollisionFilterGroupMask(self.body, -1, 0, 0)
        c.performCollisionDetection()
        c.setCollisionFilterGroupMask(self.body, -1, 1, -1)

    def place(self, x: float, y: float, yaw: float = 0.0) -> None:
        """Set the object down in its resting orientation turned by ``yaw``, its centroid over (x, y)."""
        rest = rest_of(self.object_id)
        orn = _multiply(_yaw_quaternion(yaw), np.array(rest.orientation))
        rot = np.array(self.sim.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        offset = rot @ np.array(rest.centroid)
        c = self.sim.client
        c.resetBasePositionAndOrientation(self.body, (x - offset[0], y - offset[1], rest.z), tuple(orn))
        c.resetBaseVelocity(self.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def _centroid_and_orientation(self) -> tuple[np.ndarray, Any]:
        pos, orn = self.sim.client.getBasePositionAndOrientation(self.body)
        rot = np.array(self.sim.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(pos) + rot @ np.array(rest_of(self.object_id).centroid), orn

    def resting_pose(self) -> tuple[float, float, float]:
        """Where the object came to rest: its centroid's (x, y) and its turn about the vertical from its resting
        orientation (the next attempt sets it down there)."""
        centroid, orn = self._centroid_and_orientation()
        rest = np.array(rest_of(self.object_id).orientation)
        inverse = np.array([-rest[0], -rest[1], -rest[2], rest[3]])
        turn = _multiply(np.array(orn), inverse)
        yaw = math.atan2(2 * (turn[3] * turn[2] + turn[0] * turn[1]), 1 - 2 * (turn[1] ** 2 + turn[2] ** 2))
        return (float(centroid[0]), float(centroid[1]), float(yaw))

    def position(self) -> tuple[float, float, float]:
        """The object's centroid (m)."""
        return tuple(float(v) for v in self._centroid_and_orientation()[0])  # type: ignore[return-value]

    def lifted_and_held(self, robot_body: int, finger_links: tuple[int, ...]) -> bool:
        """The cube's physical test: the centroid raised by LIFT_HEIGHT and touching every finger."""
        if self.position()[2] < rest_of(self.object_id).height + LIFT_HEIGHT:
            return False
        c = self.sim.client
        return all(len(c.getContactPoints(robot_body, self.body, link, -1)) > 0 for link in finger_links)
