"""The diverse-objects task's env: the cube's env with an object of PyBullet's random set in place of the cube
(``sim/objects.py`` says what the task is). Only what differs is here: the target, loaded when its episode starts;
the object's yaw drawn with it; and the object's id carried in the state, so that an attempt simulated from a
state (the counterfactual branch, in this process or another) picks the state's object.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from sparq_replay.config import EnvConfig
from sparq_replay.errors import SparqError
from sparq_replay.sim.env import AttemptState, PickCubeEnv
from sparq_replay.sim.objects import ObjectTarget, object_for

SAFE_LOADS = 1_500
"""Objects one process may load before the env refuses to go on. Measured here (docs/results/task-objects.md): in
one process the oracle's first attempts held at 0.92-0.96 for 1,600 episodes and then fell to 0.045 for the next
200 and to 0 after, though a new env given the same states picked them; the cause is not found (a new simulator every 200
objects did not cure it). Until it is, the env stops before that point rather than write a log that is wrong."""
_LOADS = [0]
"""Objects loaded in this process so far, by every env of the task."""


class ObjectsLimitError(SparqError):
    """The objects task's measured limit was reached in this process."""


class PickObjectEnv(PickCubeEnv):
    """UR5 picking of one random object per episode (DIRECT mode, one simulator per env)."""

    def __init__(self, config: EnvConfig | None = None, gamma: float = 0.7, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> None:
        super().__init__(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)
        self._base = self._pristine
        """The scene without an object: every object is loaded into it, so that a loaded object's physics does
        not depend on the objects before it."""
        self._object = -1
        """The committed state's object."""

    def _make_target(self) -> Any:
        return ObjectTarget(self.sim)

    def _enter_episode(self) -> None:
        self._object, yaw = object_for(self.seed_value, self.episode, self.stream)
        self._cube_pose = (self._cube_pose[0], self._cube_pose[1], yaw)

    def _committed(self) -> tuple[Any, ...]:
        return (*super()._committed(), self._object)

    def _commit(self, saved: tuple[Any, ...]) -> None:
        super()._commit(saved[:-1])
        self._object = saved[-1]

    def _commit_state(self, state: AttemptState) -> None:
        if state.target < 0:
            raise ValueError("a state of the objects task names its object (AttemptState.target)")
        super()._commit_state(state)
        self._object = state.target

    def state(self) -> AttemptState:
        return dataclasses.replace(super().state(), target=self._object)

    def object_id(self) -> int:
        """The committed state's object (its id in ``pybullet_data/random_urdfs``)."""
        return self._object

    def _begin_attempt(self) -> None:
        if self.task.object_id != self._object:
            if _LOADS[0] >= SAFE_LOADS:
                raise ObjectsLimitError(f"the objects task has loaded {SAFE_LOADS} objects in this process, the most "
                                        "it is measured to pick right (docs/results/task-objects.md); run shorter "
                                        "or in more processes")
            _LOADS[0] += 1
            self.task.unload()
            self.sim.restore_state(self._base)
            self.task.load(self._object)
            if self._pristine != self._base:
                self.sim.discard_state(self._pristine)
            self._pristine = self.sim.save_state()
        super()._begin_attempt()


class DiverseObjects:
    """The task: one of PyBullet's 1,000 random objects per episode, the oracle aiming at its centroid."""

    name: ClassVar[str] = "objects"
    summary: ClassVar[str] = ("experimental: a UR5 picks one of PyBullet's 1,000 random objects per episode (900 "
                              "train, 100 held out); the oracle aims at the centroid and is not always right; at most "
                              "1,500 objects a process")
    attempt_model: ClassVar[bool] = False
    state_in_log: ClassVar[bool] = False
    """The log holds the object's x, y and yaw, not which object it is (it follows from the seed and episode, but
    the resimulated replays do not yet take it from there)."""

    def make_env(self, config: EnvConfig, gamma: float, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> PickObjectEnv:
        return PickObjectEnv(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)
