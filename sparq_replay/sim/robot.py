"""The UR5 arm with sparq-replay's parallel-jaw gripper: loading, inverse kinematics and motion.

The arm is the official UR5 description shipped by the ``example-robot-data`` package (BSD-3). Its URDF is read
from the installed package, our own gripper (``assets/gripper.urdf``) is joined to its ``tool0`` frame by a
fixed joint, and the merged description is written to a cache folder with absolute mesh paths, so that the arm
and gripper are one rigid multibody (no constraint drift between them).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import pybullet

from sparq_replay.errors import SparqError
from sparq_replay.sim.bullet import ASSETS, Simulator

UR5_URDF = "robots/ur_description/urdf/ur5_robot.urdf"
ARM_JOINTS = (
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
)
FINGER_JOINTS = ("finger_left_joint", "finger_right_joint")
#: A comfortable elbow-up configuration used as the rest pose and as the IK seed.
REST_POSE = (0.0, -1.9, 1.9, -1.57, -1.57, 0.0)
#: Gripper pointing straight down (tool z along world -z), fingers closing along world y.
DOWN = (1.0, 0.0, 0.0, 0.0)
FINGER_OPEN = 0.045
FINGER_FORCE = 40.0
ARM_FORCE = 300.0


class AssetError(SparqError):
    """The UR5 description could not be found in the installed packages."""


def example_robot_data_share() -> Path:
    """The ``share/`` folder of the installed ``example-robot-data`` package (pybullet's search path for it)."""
    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError as err:
        raise AssetError("the UR5 description needs the 'example-robot-data' package; pip install it") from err
    for f in files:
        if str(f).endswith(UR5_URDF):
            path = Path(str(f.locate())).resolve()
            return path.parents[len(Path(UR5_URDF).parts)]
    raise AssetError(f"example-robot-data is installed but holds no {UR5_URDF}")


def merged_urdf_path(visuals: bool = False) -> Path:
    """Write (once, keyed by content) the UR5 + gripper URDF and return its path.

    Without ``visuals`` (the default) every ``<visual>`` element is left out: nothing draws the arm (the labelling
    page's picture holds the table and the cube only), visual shapes take no part in the dynamics, and parsing the
    UR5's COLLADA meshes was 0.53 of the 0.55 s a load took, paid by every env, cell and online run.
    ``tests/test_env.py`` checks that the physics without them is the full model's, bit for bit."""
    share = example_robot_data_share()
    ur5 = (share / "example-robot-data" / UR5_URDF).read_text()
    gripper = (ASSETS / "gripper.urdf").read_text()
    key = hashlib.sha256((ur5 + gripper + str(share) + f"visuals={visuals}").encode()).hexdigest()[:16]
    cache = Path(os.environ.get("SPARQ_REPLAY_CACHE", Path(tempfile.gettempdir()) / "sparq-replay-assets"))
    target = cache / f"ur5_gripper_{key}.urdf"
    if target.exists():
        return target
    robot = ET.fromstring(ur5.replace("package://", f"{share}/"))
    for elem in ET.fromstring(gripper):
        if elem.tag in ("link", "joint"):
            robot.append(elem)
    if not visuals:
        for link in robot.iter("link"):
            for visual in link.findall("visual"):
                link.remove(visual)
    mount = ET.SubElement(robot, "joint", name="tool0_gripper_joint", type="fixed")
    ET.SubElement(mount, "parent", link="tool0")
    ET.SubElement(mount, "child", link="gripper_palm")
    ET.SubElement(mount, "origin", xyz="0 0 0", rpy="0 0 0")
    cache.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=cache, suffix=".urdf")
    with os.fdopen(fd, "wb") as fh:
        fh.write(ET.tostring(robot))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, target)
    return target


@dataclass(frozen=True)
class GraspOutcome:
    """What one simulated pick attempt did, as the robot saw it."""

    tcp_at_grasp: tuple[float, float, float]
    """Tool centre point when the fingers started closing (m, world frame)."""


class UR5Gripper:
    """The arm and gripper: knows how to move, nothing about cubes or rewards."""

    def __init__(self, sim: Simulator, visuals: bool = False) -> None:
        self.sim = sim
        self.body = sim.load_urdf("ur5", merged_urdf_path(visuals), fixed=True)
        c = sim.client
        names = {c.getJointInfo(self.body, j)[1].decode(): j for j in range(c.getNumJoints(self.body))}
        links = {c.getJointInfo(self.body, j)[12].decode(): j for j in range(c.getNumJoints(self.body))}
        self.arm = [names[n] for n in ARM_JOINTS]
        self.fingers = [names[n] for n in FINGER_JOINTS]
        self.tcp = links["gripper_tcp"]
        self.finger_links = tuple(self.fingers)
        movable = [j for j in range(c.getNumJoints(self.body)) if c.getJointInfo(self.body, j)[2] != pybullet.JOINT_FIXED]
        self._movable = movable
        self._lower = [c.getJointInfo(self.body, j)[8] for j in self.arm]
        self._upper = [c.getJointInfo(self.body, j)[9] for j in self.arm]
        for j in range(-1, c.getNumJoints(self.body)):
            c.changeDynamics(self.body, j, activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING)
        for j in self.fingers:
            c.changeDynamics(self.body, j, lateralFriction=1.5, spinningFriction=0.01)
        # The arm links never need to touch the scene: only the gripper does. Fewer contact pairs, faster steps.
        gripper_links = {links["gripper_palm"], *self.fingers, self.tcp}
        for j in range(-1, c.getNumJoints(self.body)):
            if j not in gripper_links:
                c.setCollisionFilterGroupMask(self.body, j, 0, 0)
        self.reset(REST_POSE)

    def ik(self, position: tuple[float, float, float]) -> list[float]:
        """Arm joint angles that put the tool centre point at ``position`` pointing down."""
        c = self.sim.client
        sol = c.calculateInverseKinematics(
            self.body, self.tcp, position, DOWN,
            lowerLimits=self._lower, upperLimits=self._upper,
            jointRanges=[u - lo for lo, u in zip(self._lower, self._upper, strict=True)], restPoses=list(REST_POSE),
            maxNumIterations=100, residualThreshold=1e-5,
        )
        index = {j: i for i, j in enumerate(self._movable)}
        return [sol[index[j]] for j in self.arm]

    def reset(self, arm_angles: tuple[float, ...] | list[float], finger: float = FINGER_OPEN) -> None:
        """Place the arm kinematically (no dynamics) with the fingers at ``finger``, all at rest."""
        c = self.sim.client
        for j, q in zip(self.arm, arm_angles, strict=True):
            c.resetJointState(self.body, j, q, 0.0)
        for j in self.fingers:
            c.resetJointState(self.body, j, finger, 0.0)
        self.command_arm(arm_angles)
        self.command_fingers(finger)

    def command_arm(self, arm_angles: list[float] | tuple[float, ...], max_velocity: float = 2.0) -> None:
        """Set position targets for the arm joints (the motors act as the simulation steps)."""
        c = self.sim.client
        for j, q in zip(self.arm, arm_angles, strict=True):
            c.setJointMotorControl2(self.body, j, pybullet.POSITION_CONTROL, targetPosition=q,
                                    force=ARM_FORCE, maxVelocity=max_velocity)

    def command_fingers(self, opening: float) -> None:
        """Drive both fingers towards ``opening`` (m from the centre line) with a bounded force."""
        c = self.sim.client
        for j in self.fingers:
            c.setJointMotorControl2(self.body, j, pybullet.POSITION_CONTROL, targetPosition=opening,
                                    force=FINGER_FORCE, maxVelocity=0.3)

    def tcp_position(self) -> tuple[float, float, float]:
        """The tool centre point (between the finger tips) in the world frame (m)."""
        state = self.sim.client.getLinkState(self.body, self.tcp, computeForwardKinematics=True)
        return tuple(float(v) for v in state[4])  # type: ignore[return-value]

    def pick(self, x: float, y: float, z_grasp: float, z_above: float, phase_steps: int) -> GraspOutcome:
        """One pick attempt at (x, y): approach above (kinematic), then descend, grasp and lift (simulated).

        Args:
            x: Target of the tool centre point (m, world frame).
            y: Target of the tool centre point (m, world frame).
            z_grasp: Height of the tool centre point when the fingers close (m).
            z_above: Height of the approach and of the lift (m).
            phase_steps: Physics steps given to each simulated phase (descent, closing, lift).
        """
        above = self.ik((x, y, z_above))
        self.reset(above)
        self.command_arm(self.ik((x, y, z_grasp)))
        self.sim.step(phase_steps)
        tcp = self.tcp_position()
        self.command_fingers(0.0)
        self.sim.step(phase_steps)
        self.command_arm(above)
        self.sim.step(phase_steps)
        return GraspOutcome(tcp_at_grasp=tcp)
