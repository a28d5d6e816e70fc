"""One replay cell (policy, budget b %, seed): replay the log under the policy, retrain SAC, evaluate.

The same policy objects and the same :class:`~sparq_replay.querying.QueryGate` as ``collect`` run here, fed
the same typed context, built from the replay stream: the observation and the logged learner's proposal,
the *counterfactual* learner's own critic diagnostics at that state, and progress statistics from the
counterfactual stream (a queried step counts the oracle branch's outcome). A fresh SAC with the log's own
learner config, seeded by the cell, learns from the stream on the online schedule.

Every cell also measures its **action gap**, a trust diagnostic at no extra cost: the mean distance (in the
stored [-1, 1] action scale) between the action its own learner draws at a step and the logged learner's action
there, over the steps after ``learning_starts`` that execute the learner's branch. It is 0 for the cell of a log's
own run (its learner draws what the log holds); a large gap says that the cell trains on another policy's actions
(off-policy data that its own policy would not have produced), where the replay's error is expected to grow.
How well it predicts the error is measured in ``docs/fidelity.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sparq_replay.config import DEFAULT_EVAL_EPISODES, QueryConfig, safe_name
from sparq_replay.learners.base import UNREAD, Learner, make_learner
from sparq_replay.querying import make_policy
from sparq_replay.querying.gate import budget_queries, build_gate
from sparq_replay.querying.registry import is_causal, prepare, reads_diagnostics
from sparq_replay.querying.tuning import query_config_for, query_digest, with_settings
from sparq_replay.replay.stream import Branch, ReplayLog, load_replay_log
from sparq_replay.replay.terms import DEFAULT_ATTEMPT_DRAWS, ReplayMode
from sparq_replay.rows import Row
from sparq_replay.sim.env import AttemptOutcome
from sparq_replay.sim.evaluate import EvalResult, Evaluator
from sparq_replay.stats.metrics import budget_metrics

REPLAY_VERSION = 3
"""The cells' machinery, recorded with every frontier folder (a folder of another version is refused). 3: a
cell's episode also ends where its own executed outcome ends it (a queried success the log's learner did not
have), for its policy's progress statistics and its per-episode columns; 2: every member's proposal is drawn in
every mode, as the online learner draws it, so that the cell of a log's own policy, budget and seed is the logged
run (``tests/test_self_replay.py``); 1 (before): no draws in ``logged`` mode, and the learners' noise drifted
from the online run's."""


@dataclass(frozen=True)
class StepOutcome:
    """One executed transition's outcome as a cell stores it."""

    next_obs: np.ndarray
    reward: float
    success: bool
    dist: float
    terminated: bool
    truncated: bool

    @classmethod
    def simulated(cls, out: AttemptOutcome) -> StepOutcome:
        """An attempt simulated in PyBullet, as the online run stores it: its reward passes SB3's float32 vec-env
        buffer before Eq. 1 is applied to it."""
        return cls(out.obs.astype(np.float32), float(np.float32(out.reward)), out.success, out.dist, out.terminated,
                   out.truncated)

    @classmethod
    def of(cls, branch: Branch, i: int) -> StepOutcome:
        return cls(branch.next_obs[i], float(branch.reward[i]), bool(branch.success[i]), float(branch.dist[i]),
                   bool(branch.terminated[i]), bool(branch.truncated[i]))


class Evaluators:
    """One held-out evaluator per number of cubes the walk's cells ask, made when first asked; a context manager
    that closes them all."""

    def __init__(self, log: ReplayLog) -> None:
        self.log = log
        self.by_episodes: dict[int, Evaluator] = {}

    def __call__(self, episodes: int) -> Evaluator:
        if episodes not in self.by_episodes:
            cfg = self.log.config
            self.by_episodes[episodes] = Evaluator(cfg.env, dataclasses.replace(cfg.eval, episodes=episodes),
                                                   cfg.learner.gamma)
        return self.by_episodes[episodes]

    def __enter__(self) -> Evaluators:
        return self

    def __exit__(self, *exc: object) -> None:
        for evaluator in self.by_episodes.values():
            evaluator.close()


@dataclass(frozen=True)
class CellSpec:
    """What one cell replays: everything that decides its result."""

    policy: str
    budget_pct: float
    seed: int
    log: str
    curve_points: int = 4
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    sparq_tuning: str = "rate"
    replay: ReplayMode = ReplayMode.LOGGED
    """What an unqueried step executes and what the policy's progress statistics see."""
    placement: tuple[int, ...] = ()
    """The steps a placement policy (``querying.offline.PLACEMENT``) queries; empty for every other policy."""
    query: tuple[tuple[str, Any], ...] = ()
    """Query parameters set over the log's after the budget rule (``tune``'s candidates: e.g. (('patience', 5),));
    empty: the log's own."""
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS
    """The physics draws the ``chain`` mode's attempt model is fitted on (:mod:`~sparq_replay.attempts`)."""

    def __post_init__(self) -> None:  # a caller's or a record's string, as the type
        object.__setattr__(self, "replay", ReplayMode(self.replay))

    @property
    def cell_id(self) -> str:
        """Stable folder name of the cell, carrying every setting that changes its result but the log (a results
        folder holds the cells of one log): policy, budget, seed, held-out cubes, evaluations, SPARQ's tuning when
        not the default, replay mode when not the default, a placement's digest and a candidate's (``query``)."""
        mode = "" if self.replay is ReplayMode.LOGGED else f"-{self.replay.value}"
        if self.replay is ReplayMode.CHAIN and self.attempt_draws != DEFAULT_ATTEMPT_DRAWS:
            mode += f"-d{self.attempt_draws}"
        tuning = "" if self.sparq_tuning == "rate" else f"-t{self.sparq_tuning}"
        mask = ""
        if self.placement:
            digest = hashlib.blake2b(np.asarray(self.placement, dtype=np.int64).tobytes(), digest_size=6).hexdigest()
            mask = f"-m{digest}"
        if self.query:
            mask += f"-q{query_digest(self.query)}"
        evals = f"-e{self.eval_episodes}x{self.curve_points}"
        return safe_name(f"{self.policy}-b{self.budget_pct:g}-s{self.seed}{evals}{tuning}{mode}{mask}")


@dataclass(frozen=True)
class CellResult:
    """A finished cell: its frontier row, its chosen steps, its evaluation curve."""

    row: dict[str, Any]
    queries: list[int]
    curve: list[dict[str, Any]]
    reasons: list[str] = dataclasses.field(default_factory=list)
    """The policy's stated reason for each query (e.g. SPARQ's 'worsening' or 'stagnation')."""


def cell_query_config(base: QueryConfig, spec: CellSpec) -> QueryConfig:
    """The log's query parameters with the cell's budget, by the one rule online runs share, then the cell's own
    ``query`` settings over them."""
    return with_settings(query_config_for(base, spec.budget_pct, spec.sparq_tuning), spec.query)


@cache
def cached_log(path: str) -> ReplayLog:
    """One load per worker process: every cell of a frontier reads the same log."""
    return load_replay_log(Path(path))


class Member:
    """One cell's own state in a lockstep replay: its policy and gate (the same objects as ``collect``), its
    chosen steps and its stream statistics."""

    def __init__(self, spec: CellSpec, log: ReplayLog, gain: np.ndarray) -> None:
        self.spec = spec
        steps = log.steps
        self.query_config = cell_query_config(log.config.query, spec)
        self.policy = make_policy(spec.policy, self.query_config)
        self.budget_queries = budget_queries(self.query_config.budget_pct, steps)
        prepare(self.policy, gain, self.budget_queries)
        if spec.placement:
            if not hasattr(self.policy, "place"):
                raise ValueError(f"cell {spec.cell_id}: policy {spec.policy!r} takes no placement")
            if len(spec.placement) > self.budget_queries:
                raise ValueError(f"cell {spec.cell_id}: {len(spec.placement)} placed steps exceed the budget "
                                 f"of {self.budget_queries}")
            self.policy.place(spec.placement)
        self.gate = build_gate(self.policy, self.query_config, steps, spec.seed)
        self.reads_diagnostics = reads_diagnostics(self.policy)
        self.curve_at = {round(steps * k / spec.curve_points) for k in range(1, spec.curve_points)}
        self.queries: list[int] = []
        self.reasons: list[str] = []
        self.curve: list[dict[str, Any]] = []
        self.stream_return, self.stream_successes = 0.0, 0
        self.gap_sum, self.gap_steps = 0.0, 0
        self.episodes = 0
        """Episodes as the cell's stream ends them (the log's ends, and its own executed outcomes')."""


@dataclass(frozen=True)
class MemberStep:
    """What one member did at one step: executed (the action stored, its reward under Eq. 1, its outcome) and,
    when the teacher's answer was executed, the shadow transition of its own proposal."""

    action: np.ndarray
    reward_eff: float
    outcome: StepOutcome
    shadow: tuple[np.ndarray, float] | None


def member_diagnostics(model: Learner, members: Sequence[Member], obs: np.ndarray, proposals: np.ndarray) -> list[Any]:
    """Each member's learner diagnostics at ``obs`` (one for all, or a row each) and its proposal, from one learner
    call a step, or UNREAD for a member whose policy never reads them (and no call when none does)."""
    if not any(m.reads_diagnostics for m in members):
        return [UNREAD] * len(members)
    got = model.diagnostics(obs, proposals)
    return [d if m.reads_diagnostics else UNREAD for m, d in zip(members, got, strict=True)]


def store(model: Learner, everyone: np.ndarray, obs: np.ndarray, done: Sequence[MemberStep]) -> None:
    """The step's transitions into each member's buffer: the shadows first (as SB3 stores them online), then the
    executed ones. ``obs``: the step's observation, one for all members or one row per member (a chain)."""
    shadows = [(k, d) for k, d in enumerate(done) if d.shadow is not None]
    if shadows:
        listed = np.array([k for k, _ in shadows])
        add_transitions(model, listed, obs[listed] if obs.ndim == 2 else obs,
                        [(d.shadow[0], d.shadow[1], d.outcome) for _, d in shadows])  # type: ignore[index]
    add_transitions(model, everyone, obs, [(d.action, d.reward_eff, d.outcome) for d in done])


def evaluate_due(model: Learner, members: Sequence[Member], evaluators: Evaluators, steps_done: int) -> None:
    """The held-out evaluations due after ``steps_done`` steps (each member's curve points)."""
    for k, member in enumerate(members):
        if steps_done in member.curve_at:
            result = evaluators(member.spec.eval_episodes).evaluate(model.actor(k))
            member.curve.append(curve_row(member.spec, steps_done, result))


def add_transitions(model: Learner, members: np.ndarray, obs: np.ndarray,
         rows: Sequence[tuple[np.ndarray, float, StepOutcome]]) -> None:
    """One transition (action, reward, outcome) per listed member, from the step's observation (one for all, or
    one row per listed member)."""
    rows_obs = obs if obs.ndim == 2 else np.tile(obs, (len(members), 1))  # one per member (a chain), or shared
    model.add(members, rows_obs, np.stack([o.next_obs for _, _, o in rows]),
              np.stack([a for a, _, _ in rows]), np.asarray([r for _, r, _ in rows], dtype=np.float64),
              np.array([o.terminated for _, _, o in rows]), np.array([o.truncated for _, _, o in rows]))


def cell_result(member: Member, log: ReplayLog, final: EvalResult, wall_time: float) -> CellResult:
    spec, config = member.spec, log.config
    used = len(member.queries)
    costs = budget_metrics(member.stream_return, used, member.stream_successes, member.episodes, log.steps,
                           config.env.max_attempts, config.learner.query_cost)
    row = {
        "policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "causal": is_causal(spec.policy),
        "log_run_id": log.run.manifest.run_id, "steps": log.steps, "episodes": member.episodes,
        "success_rate": final.success_rate, "first_attempt_success": final.first_attempt_success,
        "final_dist_median": final.final_dist_median, "final_dist_mad": final.final_dist_mad,
        "queries_used": used, "budget_queries": member.budget_queries, **dataclasses.asdict(costs),
        "stream_successes": member.stream_successes, "query_cost": config.learner.query_cost,
        "sparq_cooldown": member.query_config.cooldown if spec.policy == "sparq" else -1,
        "action_gap": member.gap_sum / member.gap_steps if member.gap_steps else math.nan,
        "wall_time": wall_time,
    }
    return CellResult(row, member.queries, member.curve, member.reasons)


def curve_row(spec: CellSpec, step: int, result: EvalResult) -> Row:
    return {"policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "step": step,
            **dataclasses.asdict(result)}


class Walk:
    """What every lockstep walk of cells shares, whatever it walks: the log and its mode, one member per cell, the
    held-out evaluators, the learner (one member per cell), the training on the online schedule, the evaluations
    due and the final one. A context manager that closes everything it opened (:meth:`enter` adds more)."""

    def __init__(self, specs: Sequence[CellSpec], log: ReplayLog | None, learner: str, threads: int) -> None:
        torch.set_num_threads(threads)
        self.started = time.perf_counter()
        self.log = walk_log_of(specs, log)
        self.mode = walk_mode_of(specs)
        gain = self.log.gain()
        self.members = [Member(spec, self.log, gain) for spec in specs]
        self.config = self.log.config.learner
        self.everyone = np.arange(len(self.members))
        self._closing = ExitStack()
        self.evaluators = self._closing.enter_context(Evaluators(self.log))
        self.model = make_learner(learner, self.config, self.evaluators(specs[0].eval_episodes).env,
                                  [s.seed for s in specs], 2 * self.log.steps)

    def enter(self, resource: Any) -> Any:
        """``resource`` entered, and closed with the walk."""
        return self._closing.enter_context(resource)

    def after_step(self, step: int) -> None:
        """Training on the online schedule after step ``step``, then the evaluations due."""
        config = self.config
        if step + 1 > config.learning_starts and (step + 1) % config.train_freq == 0:
            self.model.train(gradient_steps=config.gradient_steps, batch_size=config.batch_size)
        evaluate_due(self.model, self.members, self.evaluators, step + 1)

    def results(self) -> tuple[list[CellResult], Learner]:
        """Every member's final evaluation and result (a walk's cells share its time), and the learner."""
        finals = []
        for k, member in enumerate(self.members):
            finals.append(self.evaluators(member.spec.eval_episodes).evaluate(self.model.actor(k)))
            member.curve.append(curve_row(member.spec, self.log.steps, finals[-1]))
        share = (time.perf_counter() - self.started) / len(self.members)
        return [cell_result(m, self.log, final, share) for m, final in zip(self.members, finals, strict=True)], \
            self.model

    def __enter__(self) -> Walk:
        return self

    def __exit__(self, *exc: object) -> None:
        self._closing.close()


def walk_log_of(specs: Sequence[CellSpec], log: ReplayLog | None) -> ReplayLog:
    """The one log the cells share (loaded once per process if not given)."""
    if not specs:
        raise ValueError("no cells to run")
    logs = {s.log for s in specs}
    if len(logs) != 1:
        raise ValueError(f"cells of one lockstep walk must share a log, got {sorted(logs)}")
    return log or cached_log(specs[0].log)


def walk_mode_of(specs: Sequence[CellSpec]) -> ReplayMode:
    """The one replay mode the cells share."""
    modes = {s.replay for s in specs}
    if len(modes) != 1:
        raise ValueError(f"cells of one lockstep walk share one replay mode, got {sorted(modes)}")
    return ReplayMode(modes.pop())
