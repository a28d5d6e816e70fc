"""The one owner of a PyBullet physics server.

Every body, every step and every saved state goes through a :class:`Simulator`, which holds its own
``BulletClient`` in DIRECT mode; nothing in this package touches pybullet's global connection. Sleeping is
disabled and overlapping pairs are deterministic, so that ``restore_state`` followed by the same commands gives
the same numbers bit for bit: the counterfactual oracle branch stands on that.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from sparq_replay.sim._quiet import quiet_fds

with quiet_fds(2):  # pybullet prints its build time on stderr at import
    import pybullet
from pybullet_utils.bullet_client import BulletClient

ASSETS = Path(str(resources.files("sparq_replay.sim") / "assets"))

#: Physics step of every simulation (s); PyBullet's default.
TIME_STEP = 1.0 / 240.0
#: Constraint-solver iterations per step: 20 grasps as reliably as the default 50 here, 1.5x faster.
SOLVER_ITERATIONS = 20


class Simulator:
    """A PyBullet server in DIRECT mode with named bodies and in-memory state snapshots."""

    def __init__(self) -> None:
        with quiet_fds(1):  # pybullet prints "argv[0]=" on every DIRECT connection
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.client.resetSimulation()
        self.client.setPhysicsEngineParameter(
            fixedTimeStep=TIME_STEP,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
        )
        self.client.setGravity(0.0, 0.0, -9.81)
        self.bodies: dict[str, int] = {}
        self._states: list[int] = []

    def load_urdf(self, name: str, path: Path | str, position: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  fixed: bool = False) -> int:
        """Load a URDF under ``name``; sleeping is switched off for every body so restores stay exact."""
        body = self.client.loadURDF(
            str(path), basePosition=position, useFixedBase=fixed,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        )
        self.client.changeDynamics(body, -1, activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING)
        self.bodies[name] = body
        return body

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` fixed steps."""
        for _ in range(n):
            self.client.stepSimulation()

    def save_state(self) -> int:
        """Snapshot the whole world in memory; returns a handle for :meth:`restore_state`."""
        state = self.client.saveState()
        self._states.append(state)
        return state

    def restore_state(self, state: int) -> None:
        """Return the world to a snapshot taken by :meth:`save_state`."""
        self.client.restoreState(stateId=state)

    def discard_state(self, state: int) -> None:
        """Free a snapshot; pybullet keeps them until told otherwise."""
        self.client.removeState(state)
        self._states.remove(state)

    def close(self) -> None:
        """Disconnect the server; the object is unusable afterwards."""
        try:
            self.client.disconnect()
        except pybullet.error:
            pass

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
