"""The scripted oracle pi_h and the teacher models that make it human-like.

The oracle has explicit, privileged access to ground truth: it is handed a :class:`GroundTruth` (the cube's
true position) and answers the action that picks it. Teacher models wrap an oracle, each with its own seeded
``numpy.random.Generator``; each draws its random numbers at every call, so the random stream does not depend
on which steps happen to be queried.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sparq_replay.config import OracleConfig
from sparq_replay.sim.task import to_normalised


@dataclass(frozen=True)
class GroundTruth:
    """What the oracle may see that the learner may not."""

    cube_xy: tuple[float, float]
    """The cube's true centre (m, world frame)."""


class Oracle(Protocol):
    """Answers a query with a normalised action, or ``None`` when it abstains."""

    def answer(self, truth: GroundTruth) -> np.ndarray | None:
        """The oracle's action for the state described by ``truth``."""
        ...


class ScriptedOracle:
    """The perfect teacher: aim the gripper at the cube's true centre."""

    def answer(self, truth: GroundTruth) -> np.ndarray | None:
        return to_normalised(*truth.cube_xy).astype(np.float32)


class GaussianNoise:
    """Adds N(0, std^2) to each action coordinate (normalised units), clipped to the action box."""

    def __init__(self, inner: Oracle, std: float, rng: np.random.Generator) -> None:
        self.inner, self.std, self.rng = inner, std, rng

    def answer(self, truth: GroundTruth) -> np.ndarray | None:
        noise = self.rng.normal(0.0, self.std, size=2)
        a = self.inner.answer(truth)
        return None if a is None else np.clip(a + noise, -1.0, 1.0).astype(np.float32)


class Mistakes:
    """With probability ``rate`` answers a uniformly random action instead of the inner oracle's."""

    def __init__(self, inner: Oracle, rate: float, rng: np.random.Generator) -> None:
        self.inner, self.rate, self.rng = inner, rate, rng

    def answer(self, truth: GroundTruth) -> np.ndarray | None:
        wrong = self.rng.random() < self.rate
        random_action = self.rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
        a = self.inner.answer(truth)
        return None if a is None else (random_action if wrong else a)


class Abstain:
    """With probability ``rate`` gives no answer at all."""

    def __init__(self, inner: Oracle, rate: float, rng: np.random.Generator) -> None:
        self.inner, self.rate, self.rng = inner, rate, rng

    def answer(self, truth: GroundTruth) -> np.ndarray | None:
        abstain = self.rng.random() < self.rate
        a = self.inner.answer(truth)
        return None if abstain else a


def build_oracle(config: OracleConfig, seed: int) -> Oracle:
    """The scripted oracle wrapped in the teacher models that ``config`` switches on, seeded from ``seed``."""
    oracle: Oracle = ScriptedOracle()
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([seed, 7]).spawn(3)]
    if config.noise_std > 0:
        oracle = GaussianNoise(oracle, config.noise_std, rngs[0])
    if config.mistake_rate > 0:
        oracle = Mistakes(oracle, config.mistake_rate, rngs[1])
    if config.abstain_rate > 0:
        oracle = Abstain(oracle, config.abstain_rate, rngs[2])
    return oracle
