"""The model of one pick attempt, fitted on physics draws (:mod:`~sparq_replay.attempts.draws`).

Two parts, each chosen for what the physics showed (measured on 1,500 draws, ``docs/chain.md``):

* **where the tool closes** is a smooth function of the action alone (the arm's inverse kinematics miss the
  target by up to 3.5 cm, by the target's position; contact barely moves it): a degree-4 polynomial in the
  action's world position, fitted by least squares (numpy), 0.2 mm mean error on held-out draws;
* **success and the cube's resting pose** depend on where the tool closed relative to the cube and on the cube's
  yaw, and near the grasp boundary they are close to chaotic (a failed grasp within 5 cm knocks the cube 6–8 cm and
  turns it by about a radian): a deterministic regression would return the mean of outcomes that never occur.
  So the model *samples*: one of the ``k`` nearest physics draws (scipy's k-d tree over the closing offset in cm,
  the yaw as a point on the circle of quarter turns, and the cube's position at a tenth of the offset's weight),
  chosen with the caller's generator, gives the success and the cube's displacement (and turn). Its success
  probability is the share of those neighbours that succeeded: calibrated as the draws grow dense.

Batched: every call takes arrays of cubes and actions (one row per chain cell).

A task of many shapes (the objects task) has each draw's footprint in its draws (``sim.objects.footprint``: the
object's extents along x and y about its centroid where it rests, and its top): its neighbours are found by where
those extents lie about the closing point (in cm), and the object's position at a tenth of their weight, in place of
the cube's offset and turn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from sparq_replay.attempts.draws import Draws
from sparq_replay.sim.task import X_MAX, X_MIN, Y_MAX, Y_MIN

DEGREE = 4
NEIGHBOURS = 8
OFFSET_UNIT_M = 0.01
"""One feature unit of the closing offset: 1 cm."""
POSITION_UNIT_M = 0.10
"""One feature unit of the cube's position: 10 cm (a tenth of the offset's weight)."""


def world(action: np.ndarray) -> np.ndarray:
    """Normalised actions [n, 2] on the workspace (m), as ``sim.task.to_world`` maps one (clipped)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return np.stack([X_MIN + (a[:, 0] + 1.0) / 2.0 * (X_MAX - X_MIN),
                     Y_MIN + (a[:, 1] + 1.0) / 2.0 * (Y_MAX - Y_MIN)], axis=1)


def _poly(points: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    return np.stack([x ** i * y ** j for i in range(DEGREE + 1) for j in range(DEGREE + 1 - i)], axis=1)


def _features(cube: np.ndarray, tcp: np.ndarray, shape: np.ndarray | None = None) -> np.ndarray:
    if shape is None:  # the cube: one shape, symmetric under quarter turns
        offset = (tcp - cube[:, :2]) / OFFSET_UNIT_M
        turn = 4.0 * cube[:, 2]  # quarter turns of the cube map onto one full circle
        return np.column_stack([offset, np.cos(turn), np.sin(turn), cube[:, :2] / POSITION_UNIT_M])
    # many shapes: where the object's extents lie about the closing point (can the fingers straddle it there?)
    centre = cube[:, :2] - tcp
    extents = np.column_stack([shape[:, 0] + centre[:, 0], shape[:, 1] + centre[:, 0],
                               shape[:, 2] + centre[:, 1], shape[:, 3] + centre[:, 1], shape[:, 4]])
    return np.column_stack([extents / OFFSET_UNIT_M, cube[:, :2] / POSITION_UNIT_M])


@dataclass(frozen=True)
class Predicted:
    """Outcomes of attempts, one row each: success, where the tool closed (m) and the cube's resting pose."""

    success: np.ndarray
    tcp: np.ndarray
    rest: np.ndarray
    probability: np.ndarray
    """The share of the neighbours that succeeded: the model's success probability."""


class AttemptModel:
    """Fitted on physics draws; :meth:`sample` gives outcomes of attempts from cubes and actions."""

    def __init__(self, draws: Draws, neighbours: int = NEIGHBOURS) -> None:
        if len(draws) < neighbours:
            raise ValueError(f"an attempt model needs at least {neighbours} draws, got {len(draws)}")
        self.draws = draws
        self.neighbours = neighbours
        at = world(draws.action)
        self.tcp_coef, *_ = np.linalg.lstsq(_poly(at), draws.tcp - at, rcond=None)
        self.shaped = draws.shape is not None
        """Fitted on targets of many shapes (each draw's footprint among its features): its queries need theirs."""
        self.tree = cKDTree(_features(draws.cube, draws.tcp, draws.shape))
        self.displacement = draws.rest - draws.cube
        self.displacement[:, 2] = np.arctan2(np.sin(self.displacement[:, 2]), np.cos(self.displacement[:, 2]))

    def tcp(self, action: np.ndarray) -> np.ndarray:
        """Where the tool closes for each action [n, 2] (m)."""
        at = world(action)
        return at + _poly(at) @ self.tcp_coef

    def neighbours_of(self, cube: np.ndarray, action: np.ndarray,
                      shape: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The predicted closing points [n, 2] and the indices [n, k] of each attempt's nearest draws (``shape``:
        each target's footprint, [n, 5], for a model of many shapes)."""
        cube = np.atleast_2d(np.asarray(cube, dtype=np.float64))
        tcp = self.tcp(np.atleast_2d(action))
        return tcp, self._nearest(cube, tcp, shape)

    def _nearest(self, cube: np.ndarray, tcp: np.ndarray, shape: np.ndarray | None) -> np.ndarray:
        """The indices [n, k] of the draws nearest each attempt closing at ``tcp`` (each row's own arithmetic)."""
        if self.shaped != (shape is not None):
            raise ValueError("a model of many shapes needs each query's footprint, and a cube's model none")
        _, index = self.tree.query(_features(cube, tcp, None if shape is None else np.atleast_2d(shape)),
                                   k=self.neighbours)
        return np.asarray(index).reshape(len(cube), self.neighbours)

    def probability(self, cube: np.ndarray, action: np.ndarray, shape: np.ndarray | None = None) -> np.ndarray:
        """Each attempt's success probability: the share of its neighbours that succeeded."""
        _, index = self.neighbours_of(cube, action, shape)
        return self.draws.success[index].mean(axis=1)

    def sample(self, cube: np.ndarray, action: np.ndarray, rng: np.random.Generator,
               shape: np.ndarray | None = None) -> Predicted:
        """One outcome per attempt: a neighbour drawn with ``rng`` (one draw per row, whatever the outcome) gives
        the success and the cube's displacement; a success leaves the cube where the neighbour's did."""
        cube = np.atleast_2d(np.asarray(cube, dtype=np.float64))
        tcp, index = self.neighbours_of(cube, action, shape)
        return self._predicted(cube, tcp, index, rng.integers(0, self.neighbours, len(cube)))

    def sample_rows(self, cube: np.ndarray, action: np.ndarray, rngs: Sequence[np.random.Generator],
                    shape: np.ndarray | None = None) -> Predicted:
        """One outcome per row as :meth:`sample` gives each row alone with its own generator (``rngs[i]``), bit
        for bit, in one neighbour query: the closing points row by row (a product's bits may depend on its rows'
        count), the features and the k-d tree's query (each row's own arithmetic) for all at once."""
        cube = np.atleast_2d(np.asarray(cube, dtype=np.float64))
        at = world(np.atleast_2d(action))
        poly = _poly(at)
        tcp = at + np.concatenate([poly[i:i + 1] @ self.tcp_coef for i in range(len(at))])
        index = self._nearest(cube, tcp, shape)
        return self._predicted(cube, tcp, index, [int(r.integers(0, self.neighbours, 1)[0]) for r in rngs])

    def _predicted(self, cube: np.ndarray, tcp: np.ndarray, index: np.ndarray, chosen: object) -> Predicted:
        """The outcomes of the neighbours ``chosen`` (one per row, among its ``index`` row)."""
        pick = index[np.arange(len(cube)), chosen]
        rest = cube + self.displacement[pick]
        rest[:, 2] = np.arctan2(np.sin(rest[:, 2]), np.cos(rest[:, 2]))
        return Predicted(self.draws.success[pick].copy(), tcp, rest, self.draws.success[index].mean(axis=1))
