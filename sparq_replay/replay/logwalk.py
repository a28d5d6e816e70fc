"""The walk of cells along the log's own trajectory (``logged``, ``own-actions`` and ``own`` replay): every cell
sees the log's states in the log's order; an unqueried step executes the logged learner's action (``logged``) or
the cell's own proposal simulated again from the logged state (the own modes). See :mod:`~sparq_replay.replay.cell`
for what a cell is, and :mod:`~sparq_replay.replay.chain` for the walk in which each cell lives its own episodes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sparq_replay.learners.base import DEFAULT_LEARNER, Learner
from sparq_replay.learners.gated_sac import step_rewards
from sparq_replay.querying.gate import oracle_executes
from sparq_replay.replay.cell import (
    CellResult,
    CellSpec,
    Member,
    MemberStep,
    StepOutcome,
    Walk,
    member_diagnostics,
    store,
)
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.sim.env import PickCubeEnv, as_executed


class Resimulator:
    """The own-proposal modes' physics: an attempt simulated from a logged pre-attempt state. A context manager
    that closes its world."""

    def __init__(self, log: ReplayLog, mode: ReplayMode) -> None:
        mode.check(log)
        self.log = log
        self.env = PickCubeEnv(log.config.env, gamma=log.config.learner.gamma)

    def attempt(self, i: int, action: np.ndarray) -> StepOutcome:
        return StepOutcome.simulated(self.env.attempt_from(self.log.state(i), as_executed(action)))

    def __enter__(self) -> Resimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.env.close()


def walk_logged(specs: Sequence[CellSpec], log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER,
              threads: int = 1) -> tuple[list[CellResult], Learner]:
    """Replay, retrain and evaluate cells of one log in lockstep, one learner member per cell.

    Every cell walks the log with its own policy, gate and context; the learner's diagnostics come from one call
    for all members (skipped when no member's policy reads them); members are trained together on the online
    schedule. A cell's result does not depend on which other cells share its walk (members are independent, and
    the batched learner is bit-equal to SB3 member by member). ``threads``: torch threads (one per core).

    Each step of the log is four named parts: :func:`_propose` (every member's proposal and diagnostics),
    :func:`_decide_and_execute` (each member's gate, the branch it executes, and its statistics), :func:`store`
    and the training on the online schedule, and the evaluations due (:func:`evaluate_due`).
    """
    with Walk(specs, log, learner, threads) as walk:
        log, mode, members, model = walk.log, walk.mode, walk.members, walk.model
        physics = walk.enter(Resimulator(log, mode)) if mode.own_proposals else None
        episode_over = log.episode_over()
        for step in range(log.steps):
            drawn, proposals, diagnostics = _propose(model, members, log, step, mode)
            done = [_decide_and_execute(member, log, step, proposals[k], diagnostics[k], physics, mode,
                                        bool(episode_over[step]), drawn[k])
                    for k, member in enumerate(members)]
            store(model, walk.everyone, log.obs[step], done)
            walk.after_step(step)
        return walk.results()


def _propose(model: Learner, members: Sequence[Member], log: ReplayLog, step: int,
             mode: ReplayMode) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """Every member's drawn proposal, the proposal its gate sees, and its diagnostics there.

    Every mode draws each member's proposal, as its online learner would have drawn it, so that the members'
    generators advance as online; ``logged`` then shows (and executes) the log's learner action instead."""
    obs = log.obs[step]
    drawn = model.propose(np.tile(obs, (len(members), 1)), step)
    proposals = drawn if mode.own_proposals else np.tile(log.learner.action[step], (len(members), 1))
    return drawn, proposals, member_diagnostics(model, members, obs, proposals)


def _decide_and_execute(member: Member, log: ReplayLog, step: int, proposal: np.ndarray, diagnostics: Any,
                        physics: Resimulator | None, mode: ReplayMode, log_episode_over: bool,
                        drawn: np.ndarray) -> MemberStep:
    """One member's step: its gate decides; the oracle's logged branch executes if asked (and answered), else the
    learner's (the log's, or its own proposal simulated again); its statistics, gap and progress are updated."""
    obs = log.obs[step]
    context = member.gate.context(step, int(log.episode[step]), int(log.t[step]), obs, proposal, diagnostics)
    decision = member.gate.decide(context)
    teacher_executes = oracle_executes(decision, not log.abstained[step])
    logged = StepOutcome.of(log.oracle if teacher_executes else log.learner, step)
    outcome = physics.attempt(step, proposal) if physics and not teacher_executes else logged
    if decision.query:
        member.queries.append(step)
        member.reasons.append(decision.reason)
    config = log.config.learner
    answer = log.oracle.action[step]
    rewards = step_rewards(outcome.reward, decision.query, teacher_executes, proposal, answer, config)
    shadow = None if math.isnan(rewards.reward_shadow) else (proposal, rewards.reward_shadow)
    if not teacher_executes and step >= config.learning_starts:
        member.gap_sum += float(np.linalg.norm(drawn - log.learner.action[step]))
        member.gap_steps += 1
    seen = outcome if mode.own_progress or not mode.own_proposals else logged
    # The episode ends where the log's does or where the cell's own executed outcome ends it: a cell that queried a
    # step the log's learner failed sees the teacher's success end its episode, as online.
    ended = log_episode_over or seen.terminated or seen.truncated
    member.gate.observe(seen.reward, seen.dist, ended)
    member.episodes += int(ended)
    member.stream_return += outcome.reward
    member.stream_successes += int(outcome.success)
    return MemberStep(answer if teacher_executes else proposal, rewards.reward_eff, outcome, shadow)
