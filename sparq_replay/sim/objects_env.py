"""The diverse-objects task's env: the cube's env with an object of PyBullet's random set in place of the cube
(``sim/objects.py`` says what the task is). Only what differs is here: the target, loaded when its episode starts;
the object's yaw drawn with it; and the object's id carried in the state, so that an attempt simulated from a
state (the counterfactual branch, in this process or another) picks the state's object.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.sim.env import AttemptState, PickCubeEnv
from sparq_replay.sim.objects import ObjectTarget, footprint, object_for


class PickObjectEnv(PickCubeEnv):
    """UR5 picking of one random object per episode (DIRECT mode, one simulator per env)."""

    def __init__(self, config: EnvConfig | None = None, gamma: float = 0.7, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> None:
        self._object = -1
        """The committed state's object."""
        super().__init__(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)

    def _build(self) -> None:
        super()._build()
        self._base = self._pristine
        """The scene without an object: every object is loaded into it, so that a loaded object's physics does
        not depend on the objects before it."""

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

    def attempt_shape(self, state: AttemptState) -> np.ndarray:
        return footprint(state.target, state.cube_pose[2])

    def object_id(self) -> int:
        """The committed state's object (its id in ``pybullet_data/random_urdfs``)."""
        return self._object

    def _begin_attempt(self) -> None:
        if self.task.object_id != self._object:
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
    summary: ClassVar[str] = ("experimental: a UR5 picks one of PyBullet's 1,000 random objects per episode (899 "
                              "train, 100 held out; one mesh is broken); the oracle aims at the centroid and is not "
                              "always right")
    attempt_model: ClassVar[bool] = True
    """Fitted on this task's physics draws, each object's footprint among its inputs (``attempts/model.py``)."""
    state_in_log: ClassVar[bool] = True
    """The log holds the object's x, y and yaw; which object it is follows from the seed and episode
    (:meth:`targets`), so a logged state is whole and the resimulated replays simulate it again."""

    def targets(self, seed: int, episodes: np.ndarray) -> np.ndarray:
        """Each episode's object in a run whose objects are seeded ``seed`` (training stream)."""
        ids = {int(e): object_for(seed, int(e), 0)[0] for e in np.unique(episodes)}
        return np.array([ids[int(e)] for e in episodes], dtype=np.int64)

    def make_env(self, config: EnvConfig, gamma: float, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> PickObjectEnv:
        return PickObjectEnv(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)
