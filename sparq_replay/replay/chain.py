"""The chain replay: each cell lives its own episodes, as its online run would.

A cell of a ``logged`` replay trains on the log's trajectory: the logged learner's attempts and the log's cubes,
whatever its own learner would have done (docs/fidelity.md measured what that costs). In a chain each cell keeps
its own state — episode, attempt, where its cube rests, where its tool last closed — on the log's cube sequence
(episode e's cube is the log's e-th cube, ``sim.task.spawn_position``): its own learner proposes at every step (as
SB3 samples), its gate decides on its own context, the teacher answers *its* state (the scripted oracle and the
log's teacher model, seeded as the online run's, asked at every step as ``collect`` asks it), and the attempt's
outcome comes from the attempt model (``chain``) or from PyBullet (``chain-physics``, the reference). Its episode
ends on its own success or its own last attempt; its policy's progress statistics see its own outcomes. Rewards
and observations are computed exactly from the outcome (the shaping potential of ``PickCubeEnv._attempt``), so
with physics standing in for the model a chain cell *is* the online run of its policy, budget, seed and cubes
(``tests/test_chain.py``): whatever error remains in ``chain`` is the model's.

Held-out evaluation stays in physics. Cells walk in lockstep, trained together by the batched learner; each draws
its model samples from its own generator (seeded by the cell), so a cell's result does not depend on its walk's
other cells. On a log relabelled from a person the person answers where the cell's state is one the person saw,
the teacher model measured from the person's answers elsewhere, and each cell's row counts both
(:mod:`~sparq_replay.replay.chain_teacher`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sparq_replay.attempts.draws import physics_draws
from sparq_replay.attempts.measure import (
    BOUNDARY_BAND_M,
    HELD_OUT_DRAWS,
    ModelAccuracy,
    PhysicsMeasured,
    boundary_offset,
    measure,
    measure_campaigns,
)
from sparq_replay.attempts.model import AttemptModel, Predicted
from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import cube_seed_of
from sparq_replay.querying.registry import is_causal
from sparq_replay.replay.cell import DEFAULT_ATTEMPT_DRAWS, CellSpec, StepOutcome
from sparq_replay.replay.chain_teacher import ChainTeachers
from sparq_replay.replay.stream import ReplayLog, logged_attempts
from sparq_replay.replay.terms import FrontierError, ReplayMode
from sparq_replay.replay.world import Attempted
from sparq_replay.rows import Row
from sparq_replay.sim.env import AttemptState, as_executed
from sparq_replay.sim.task import attempt_reward
from sparq_replay.sim.tasks import make_env

CHAIN_STREAM = 0xC4A1
"""Mixed into a cell's seed for its attempt-model generator (apart from every generator its online run has)."""


@dataclass
class ChainState:
    """Where one cell's own chain stands before its next attempt."""

    episode: int
    attempt: int
    cube: tuple[float, float, float]
    aim: tuple[float, float]
    target: int = -1
    """The episode's object, for a task of many (``AttemptState.target``)."""

    def attempt_state(self) -> AttemptState:
        return AttemptState(self.episode, self.attempt, self.cube, self.aim, self.target)


@dataclass
class Trust:
    """How much of one chain cell's outcome rests where the attempt model is weak: of its attempts on the model,
    those whose closing offset lies within 1 cm of the model's grasp boundary (where its held-out accuracy is
    lowest: docs/results/chain.md) and those whose neighbouring draws disagree on success (0 < p < 1)."""

    attempts: int = 0
    near_boundary: int = 0
    unsure: int = 0

    def count(self, offset: float, probability: float, edge: float) -> None:
        self.attempts += 1
        self.near_boundary += int(abs(offset - edge) < BOUNDARY_BAND_M)
        self.unsure += int(0.0 < probability < 1.0)

    def row_fields(self) -> dict[str, float | int]:
        n = self.attempts
        return {"model_attempts": n, "boundary_share": self.near_boundary / n if n else math.nan,
                "unsure_share": self.unsure / n if n else math.nan}


class ChainWorld:
    """Every cell's own chain of one walk (:class:`~sparq_replay.replay.world.World`): the world (for observations
    and, in ``chain-physics``, the attempts), the attempt model (``chain``), each cell's state, teacher, generator
    and trust figure."""

    def __init__(self, specs: Sequence[CellSpec], log: ReplayLog, mode: ReplayMode) -> None:
        other = sorted({s.policy for s in specs if not is_causal(s.policy)})
        if other:
            raise FrontierError(f"`replay` chain: {', '.join(other)} place their queries on the log's steps, which a "
                                "chain does not walk; replay them logged")
        self.log, self.physics = log, mode is ReplayMode.CHAIN_PHYSICS
        self.config = log.config
        self.env = make_env(log.config.env, log.config.learner.gamma,
                            cube_seed=cube_seed_of(log.config, log.run.manifest.seed))
        draws = {s.attempt_draws for s in specs}
        if len(draws) != 1:
            raise ValueError(f"cells of one chain walk share their attempt model, got draws {sorted(draws)}")
        self.model = None if self.physics else AttemptModel(physics_draws(log.config.env, draws.pop()))
        self.edge = math.nan if self.model is None else boundary_offset(
            np.hypot(*(self.model.draws.tcp - self.model.draws.cube[:, :2]).T), self.model.draws.success)
        self.trust = [Trust() for _ in specs]
        self.states = [self._first(0) for _ in specs]
        self.teachers = ChainTeachers(specs, log)
        self.rngs = [np.random.default_rng([s.seed, CHAIN_STREAM]) for s in specs]

    def _first(self, episode: int) -> ChainState:
        """Episode ``episode``'s first state on the log's targets (its cube, or its object and yaw)."""
        s = self.env.episode_state(episode)
        return ChainState(s.episode, 0, s.cube_pose, s.aim, s.target)

    def observe(self, step: int) -> np.ndarray:
        """Every cell's observation of its own state, [K, obs]."""
        return np.stack([self.env.observe_state(s.attempt_state()) for s in self.states]).astype(np.float32)

    def shown(self, step: int, drawn: np.ndarray) -> np.ndarray:
        return drawn

    def where(self, k: int, step: int) -> tuple[int, int]:
        return self.states[k].episode, self.states[k].attempt

    def answer(self, k: int, step: int) -> np.ndarray | None:
        """Cell ``k``'s teacher's answer at its own state (asked at every step, as online; ``chain_teacher``)."""
        state = self.states[k]
        return self.teachers.answer(k, state.episode, state.attempt, state.cube)

    def attempt(self, k: int, step: int, action: np.ndarray, teacher: bool) -> Attempted:
        """Cell ``k``'s attempt at ``action`` (as stored) from its own state, PyBullet's or the model's outcome;
        its state moves on: the next attempt of the episode, or the next episode's cube."""
        if self.physics:
            out = self.env.attempt_from(self.states[k].attempt_state(), as_executed(action))
            return self._moved(k, StepOutcome.simulated(out), out.cube_pose, out.aim)
        return self._modelled([k], [action])[0]

    def attempt_all(self, step: int, moves: Sequence[tuple[np.ndarray, bool]]) -> list[Attempted]:
        """Every cell's attempt; on the model, one query for all of them (each cell's row drawn with its own
        generator: the outcome it gets alone, bit for bit; ``tests/test_chain.py``)."""
        if self.physics:
            return [self.attempt(k, step, action, teacher) for k, (action, teacher) in enumerate(moves)]
        return self._modelled(list(range(len(moves))), [action for action, _ in moves])

    def _modelled(self, cells: list[int], actions: Sequence[np.ndarray]) -> list[Attempted]:
        """The attempts of ``cells`` at ``actions`` on the attempt model, in one query."""
        assert self.model is not None
        states = [self.states[k] for k in cells]
        shapes = [self.env.attempt_shape(s.attempt_state()) for s in states]
        got = self.model.sample_rows(np.array([s.cube for s in states]), np.stack([as_executed(a) for a in actions]),
                                     [self.rngs[k] for k in cells], None if shapes[0] is None else np.stack(shapes))
        return [self._moved(k, *self._outcome(k, s, got, row)) for row, (k, s) in enumerate(zip(cells, states,
                                                                                                strict=True))]

    def _moved(self, k: int, outcome: StepOutcome, cube: tuple[float, float, float],
               aim: tuple[float, float]) -> Attempted:
        """Cell ``k``'s state moves on after ``outcome``: the next attempt of its episode, or the next episode's."""
        state = self.states[k]
        ended = outcome.terminated or outcome.truncated
        self.states[k] = self._first(state.episode + 1) if ended else ChainState(state.episode, state.attempt + 1,
                                                                                 cube, aim, state.target)
        return Attempted(outcome, outcome, ended)

    def _outcome(self, k: int, state: ChainState, got: Predicted,
                 row: int) -> tuple[StepOutcome, tuple[float, float, float], tuple[float, float]]:
        """Cell ``k``'s outcome from row ``row`` of the model's prediction: reward and observation exactly."""
        success, aim = bool(got.success[row]), (float(got.tcp[row, 0]), float(got.tcp[row, 1]))
        rest = (float(got.rest[row, 0]), float(got.rest[row, 1]), float(got.rest[row, 2]))
        env, before = self.config.env, state.cube[:2]
        self.trust[k].count(math.dist(aim, before), float(got.probability[row]), self.edge)
        reward, truncated = attempt_reward(success, (state.aim, before), (aim, rest[:2]), state.attempt,
                                           env.shaping_scale, self.env.gamma, env.max_attempts)
        obs = self.env.observe_state(AttemptState(state.episode, state.attempt + 1, rest, aim, state.target))
        return (StepOutcome(obs.astype(np.float32), float(np.float32(reward)), success, math.dist(aim, before),
                            success, truncated), rest, aim)

    def queried(self, k: int) -> None:
        self.teachers.queried(k)

    def drawn_against(self, step: int) -> np.ndarray | None:
        return None  # no logged action at a chain's own state: its cells have no action gap

    def row_fields(self, k: int) -> Row:
        return {**self.teachers.row_fields(k), **({} if self.physics else self.trust[k].row_fields())}

    def __enter__(self) -> ChainWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.env.close()


def model_on_log(log: ReplayLog, draws: int = DEFAULT_ATTEMPT_DRAWS) -> list[tuple[str, ModelAccuracy]]:
    """The chain's attempt model measured on a log's own physics attempts, per branch (the learner's, and the
    teacher's where it answered): the states and actions a chain meets, not the draws' design."""
    model = AttemptModel(physics_draws(log.config.env, draws))
    return [(branch, measure(model, logged_attempts(log, branch))) for branch in ("learner", "teacher")]


def attempt_model_accuracy(log: ReplayLog, draws: int = DEFAULT_ATTEMPT_DRAWS, held_out: int = HELD_OUT_DRAWS,
                           pool: TaskPool | None = None) -> PhysicsMeasured:
    """The attempt model a chain replay of ``log`` walks on (its physics, ``draws`` draws) and its accuracy on
    ``held_out`` physics draws it never saw (cached as ``sparq-replay model`` caches them): what a chain cell's
    numbers rest on."""
    return measure_campaigns({log.run.manifest.run_id: log.config.env}, draws, held_out, pool)[0]

