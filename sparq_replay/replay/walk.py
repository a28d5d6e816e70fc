"""The walk of cells, written once for every replay mode: cells that share a log and a mode walk in lockstep, one
learner member per cell, each step in the same parts — every member's proposal (one learner call), each
member's gate and the action it executes (:func:`member_decides`), the world's outcomes of every member's action
(one call, which the chain's model answers at once), each member's rewards and statistics (:func:`member_step`), the
stored transitions, then training on the online schedule and the evaluations due. What an action *does* is the mode's world
(:mod:`~sparq_replay.replay.world`): the log's (:mod:`~sparq_replay.replay.log_world`) or the chain's
(:mod:`~sparq_replay.replay.chain`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sparq_replay.config import LearnerConfig
from sparq_replay.learners.base import DEFAULT_LEARNER, Learner
from sparq_replay.learners.gated_sac import step_rewards
from sparq_replay.querying.gate import oracle_executes
from sparq_replay.replay.cell import CellResult, CellSpec, Member, MemberStep, Walk, member_diagnostics, store
from sparq_replay.replay.chain import ChainWorld
from sparq_replay.replay.log_world import LogWorld
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.replay.terms import ReplayMode
from sparq_replay.replay.world import Attempted, World


def world_for(mode: ReplayMode, specs: Sequence[CellSpec], log: ReplayLog) -> World:
    """The world a replay mode names."""
    if mode in (ReplayMode.CHAIN, ReplayMode.CHAIN_PHYSICS):
        return ChainWorld(specs, log, mode)
    return LogWorld(log, mode)


def walk_cells(specs: Sequence[CellSpec], log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER,
               threads: int = 1) -> tuple[list[CellResult], Learner]:
    """Replay, retrain and evaluate cells of one log and one mode in lockstep; their results and the learner.

    Every cell walks with its own policy, gate and context; the learner's diagnostics come from one call for all
    members (skipped when no member's policy reads them); members are trained together on the online schedule. A
    cell's result does not depend on which other cells share its walk (members are independent, and the batched
    learner is bit-equal to SB3 member by member). ``threads``: torch threads (one per core)."""
    with Walk(specs, log, learner, threads) as walk:
        world: World = walk.enter(world_for(walk.mode, specs, walk.log))
        members, model = walk.members, walk.model
        for step in range(walk.log.steps):
            obs = world.observe(step)
            drawn = model.propose(obs if obs.ndim == 2 else np.tile(obs, (len(members), 1)), step)
            proposals = world.shown(step, drawn)
            diagnostics = member_diagnostics(model, members, obs, proposals)
            decided = [member_decides(world, k, member, step,
                                      Proposed(obs if obs.ndim == 1 else obs[k], proposals[k], drawn[k],
                                               diagnostics[k]))
                       for k, member in enumerate(members)]
            attempted = world.attempt_all(step, [(d.executed, d.teacher) for d in decided])
            done = [member_step(world, k, member, step, d, got, walk.config)
                    for k, (member, d, got) in enumerate(zip(members, decided, attempted, strict=True))]
            store(model, walk.everyone, obs, done)
            walk.after_step(step)
        results, trained = walk.results()
        for k, result in enumerate(results):
            result.row.update(world.row_fields(k))
        return results, trained


@dataclass(frozen=True)
class Proposed:
    """What one member's gate decides on at a step: its observation, the proposal its world shows it, its
    learner's own draw, and the learner's diagnostics there."""

    obs: np.ndarray
    proposal: np.ndarray
    drawn: np.ndarray
    diagnostics: Any


@dataclass(frozen=True)
class Decided:
    """One member's decision at a step: what its gate saw and decided, the teacher's answer, what it executes."""

    proposed: Proposed
    answer: np.ndarray | None
    decision: Any
    teacher: bool
    executed: np.ndarray


def member_decides(world: World, k: int, member: Member, step: int, proposed: Proposed) -> Decided:
    """Cell ``k``'s gate decides on its context; the teacher's answer (if asked and given) or its proposal is what
    it executes."""
    episode, attempt = world.where(k, step)
    answer = world.answer(k, step)
    decision = member.gate.decide(member.gate.context(step, episode, attempt, proposed.obs, proposed.proposal,
                                                      proposed.diagnostics))
    teacher = oracle_executes(decision, answer is not None)
    return Decided(proposed, answer, decision, teacher, answer if teacher and answer is not None else
                   proposed.proposal)


def member_step(world: World, k: int, member: Member, step: int, decided: Decided, got: Attempted,
                config: LearnerConfig) -> MemberStep:
    """Cell ``k``'s step after its world executed its decision (``got``): Eq. 1's rewards, its action gap, its
    policy's progress statistics and its stream statistics are updated."""
    proposal, drawn, answer = decided.proposed.proposal, decided.proposed.drawn, decided.answer
    decision, teacher, executed = decided.decision, decided.teacher, decided.executed
    if decision.query:
        world.queried(k)
        member.queries.append(step)
        member.reasons.append(decision.reason)
    rewards = step_rewards(got.outcome.reward, decision.query, teacher, proposal, answer, config)
    shadow = None if math.isnan(rewards.reward_shadow) else (proposal, rewards.reward_shadow)
    against = world.drawn_against(step)
    if against is not None and not teacher and step >= config.learning_starts:
        member.gap_sum += float(np.linalg.norm(drawn - against))
        member.gap_steps += 1
    member.gate.observe(got.seen.reward, got.seen.dist, got.ended)
    member.episodes += int(got.ended)
    member.stream_return += got.outcome.reward
    member.stream_successes += int(got.outcome.success)
    return MemberStep(executed, rewards.reward_eff, got.outcome, shadow)


def run_cell(spec: CellSpec, log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER) -> tuple[CellResult, Learner]:
    """Replay, retrain and evaluate one cell; returns its result and the trained learner (one member)."""
    results, model = walk_cells([spec], log, learner)
    return results[0], model
