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
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sparq_replay.config import QueryConfig, safe_name
from sparq_replay.learners.base import DEFAULT_LEARNER, UNREAD, Learner, make_learner
from sparq_replay.learners.gated_sac import step_rewards
from sparq_replay.querying import make_policy
from sparq_replay.querying.gate import budget_queries, build_gate, oracle_executes
from sparq_replay.querying.registry import is_causal, prepare, reads_diagnostics
from sparq_replay.querying.tuning import query_config_for, query_digest, with_settings
from sparq_replay.replay.stream import Branch, ReplayLog, load_replay_log
from sparq_replay.sim.env import PickCubeEnv, as_executed
from sparq_replay.sim.evaluate import EvalResult, Evaluator
from sparq_replay.stats.metrics import budget_metrics

REPLAY_VERSION = 3
"""The cells' machinery, recorded with every frontier folder (a folder of another version is refused). 3: a
cell's episode also ends where its own executed outcome ends it (a queried success the log's learner did not
have), for its policy's progress statistics and its per-episode columns; 2: every member's proposal is drawn in
every mode, as the online learner draws it, so that the cell of a log's own policy, budget and seed is the logged
run (``tests/test_self_replay.py``); 1 (before): no draws in ``logged`` mode, and the learners' noise drifted
from the online run's."""

REPLAY_MODES = ("logged", "own-actions", "own")
"""What an unqueried step of a cell executes and what its policy's progress statistics see:

* ``logged``: the log's learner branch (the logged learner's proposal and its outcome), the default;
* ``own``: the cell's own learner's proposal, simulated again from the logged pre-attempt state (schema 2),
  and the policy's progress statistics from those outcomes;
* ``own-actions``: the own proposals and outcomes for the learner, but the progress statistics of ``logged``
  (so that the two effects can be told apart in ``validate``'s decomposition).

In every mode a queried step executes the oracle's logged branch, and the states, cubes and episode boundaries
are the log's."""


@dataclass(frozen=True)
class _Outcome:
    """One executed transition's outcome as a cell stores it."""

    next_obs: np.ndarray
    reward: float
    success: bool
    dist: float
    terminated: bool
    truncated: bool

    @classmethod
    def of(cls, branch: Branch, i: int) -> _Outcome:
        return cls(branch.next_obs[i], float(branch.reward[i]), bool(branch.success[i]), float(branch.dist[i]),
                   bool(branch.terminated[i]), bool(branch.truncated[i]))


class _Resimulator:
    """The own-proposal modes' physics: an attempt simulated from a logged pre-attempt state."""

    def __init__(self, log: ReplayLog) -> None:
        if not log.has_state:
            raise ValueError(f"{log.run.path} is a schema version {log.run.manifest.schema_version} log without the "
                             "pre-attempt state; the own-proposal replay needs a log of schema 2: collect it again "
                             "with this version")
        self.log = log
        self.env = PickCubeEnv(log.config.env, gamma=log.config.learner.gamma)

    def attempt(self, i: int, action: np.ndarray) -> _Outcome:
        out = self.env.attempt_from(self.log.state(i), as_executed(action))
        # Online the executed reward passes SB3's float32 vec-env buffer before Eq. 1 is applied to it.
        return _Outcome(out.obs.astype(np.float32), float(np.float32(out.reward)), out.success, out.dist,
                        out.terminated, out.truncated)

    def close(self) -> None:
        self.env.close()


@dataclass(frozen=True)
class CellSpec:
    """What one cell replays: everything that decides its result."""

    policy: str
    budget_pct: float
    seed: int
    log: str
    curve_points: int = 4
    eval_episodes: int = 50
    sparq_tuning: str = "rate"
    replay: str = "logged"
    """What an unqueried step executes (:data:`REPLAY_MODES`)."""
    placement: tuple[int, ...] = ()
    """The steps a placement policy (``querying.offline.PLACEMENT``) queries; empty for every other policy."""
    query: tuple[tuple[str, Any], ...] = ()
    """Query parameters set over the log's after the budget rule (``tune``'s candidates: e.g. (('patience', 5),));
    empty: the log's own."""

    @property
    def cell_id(self) -> str:
        """Stable folder name of the cell, carrying every setting that changes its result but the log (a results
        folder holds the cells of one log): policy, budget, seed, held-out cubes, evaluations, SPARQ's tuning when
        not the default, replay mode when not the default, a placement's digest and a candidate's (``query``)."""
        mode = "" if self.replay == "logged" else f"-{self.replay}"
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
def _cached_log(path: str) -> ReplayLog:
    """One load per worker process: every cell of a frontier reads the same log."""
    return load_replay_log(Path(path))


class _Member:
    """One cell's own state in a lockstep replay: its policy and gate (the same objects as ``collect``), its
    chosen steps and its stream statistics."""

    def __init__(self, spec: CellSpec, log: ReplayLog, gain: np.ndarray) -> None:
        self.spec = spec
        n = log.steps
        self.qc = cell_query_config(log.config.query, spec)
        self.policy = make_policy(spec.policy, self.qc)
        self.budget = budget_queries(self.qc.budget_pct, n)
        prepare(self.policy, gain, self.budget)
        if spec.placement:
            if not hasattr(self.policy, "place"):
                raise ValueError(f"cell {spec.cell_id}: policy {spec.policy!r} takes no placement")
            if len(spec.placement) > self.budget:
                raise ValueError(f"cell {spec.cell_id}: {len(spec.placement)} placed steps exceed the budget "
                                 f"of {self.budget}")
            self.policy.place(spec.placement)
        self.gate = build_gate(self.policy, self.qc, n, spec.seed)
        self.reads_diagnostics = reads_diagnostics(self.policy)
        self.curve_at = {round(n * k / spec.curve_points) for k in range(1, spec.curve_points)}
        self.queries: list[int] = []
        self.reasons: list[str] = []
        self.curve: list[dict[str, Any]] = []
        self.stream_return, self.stream_successes = 0.0, 0
        self.gap_sum, self.gap_steps = 0.0, 0
        self.episodes = 0
        """Episodes as the cell's stream ends them (the log's ends, and its own executed outcomes')."""


def walk_cells(specs: Sequence[CellSpec], log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER,
              threads: int = 1) -> tuple[list[CellResult], Learner]:
    """Replay, retrain and evaluate cells of one log in lockstep, one learner member per cell.

    Every cell walks the log with its own policy, gate and context; the learner's diagnostics come from one call
    for all members (skipped when no member's policy reads them); members are trained together on the online
    schedule. A cell's result does not depend on which other cells share its walk (members are independent, and
    the batched learner is bit-equal to SB3 member by member). ``threads``: torch threads (one per core).
    """
    torch.set_num_threads(threads)
    t0 = time.perf_counter()
    if not specs:
        raise ValueError("no cells to run")
    logs = {s.log for s in specs}
    if len(logs) != 1:
        raise ValueError(f"cells of one lockstep walk must share a log, got {sorted(logs)}")
    log = log or _cached_log(specs[0].log)
    cfg, lc, n = log.config, log.config.learner, log.steps
    gain = log.gain()
    members = [_Member(spec, log, gain) for spec in specs]
    evaluators: dict[int, Evaluator] = {}

    def evaluator(episodes: int) -> Evaluator:
        if episodes not in evaluators:
            evaluators[episodes] = Evaluator(cfg.env, dataclasses.replace(cfg.eval, episodes=episodes), lc.gamma)
        return evaluators[episodes]

    model = make_learner(learner, lc, evaluator(specs[0].eval_episodes).env, [s.seed for s in specs], 2 * n)
    modes = {s.replay for s in specs}
    if len(modes) != 1 or not modes <= set(REPLAY_MODES):
        raise ValueError(f"cells of one lockstep walk share one replay mode of {REPLAY_MODES}, got {sorted(modes)}")
    mode = modes.pop()
    resim = _Resimulator(log) if mode != "logged" else None
    over = log.episode_over()
    any_reads = any(m.reads_diagnostics for m in members)
    everyone = np.arange(len(members))
    for i in range(n):
        obs = log.obs[i]
        # Every mode draws each member's proposal, as its online learner would have drawn it, so that the
        # members' generators advance as online; ``logged`` then executes the log's learner branch instead.
        drawn = model.propose(np.tile(obs, (len(members), 1)), i)
        proposals = drawn if resim else np.tile(log.learner.action[i], (len(members), 1))
        diags = model.diagnostics(obs, proposals) if any_reads else [UNREAD] * len(members)
        shadow: list[tuple[int, np.ndarray, float, _Outcome]] = []
        executed: list[tuple[np.ndarray, float, _Outcome]] = []
        for k, m in enumerate(members):
            proposal = proposals[k]
            ctx = m.gate.context(i, int(log.episode[i]), int(log.t[i]), obs, proposal,
                                 diags[k] if m.reads_diagnostics else UNREAD)
            decision = m.gate.decide(ctx)
            oracle_exec = oracle_executes(decision, not log.abstained[i])
            logged = _Outcome.of(log.oracle if oracle_exec else log.learner, i)
            out = resim.attempt(i, proposal) if resim and not oracle_exec else logged
            if decision.query:
                m.queries.append(i)
                m.reasons.append(decision.reason)
            sr = step_rewards(out.reward, decision.query, oracle_exec, proposal, log.oracle.action[i], lc)
            if not math.isnan(sr.reward_shadow):  # the shadow first, as SB3 stores it online
                shadow.append((k, proposal, sr.reward_shadow, out))
            executed.append((log.oracle.action[i] if oracle_exec else proposal, sr.reward_eff, out))
            if not oracle_exec and i >= lc.learning_starts:
                m.gap_sum += float(np.linalg.norm(drawn[k] - log.learner.action[i]))
                m.gap_steps += 1
            seen = logged if mode == "own-actions" else out
            # The episode ends where the log's does or where the cell's own executed outcome ends it: a cell that
            # queried a step the log's learner failed sees the teacher's success end its episode, as online.
            ended = bool(over[i]) or seen.terminated or seen.truncated
            m.gate.observe(seen.reward, seen.dist, ended)
            m.episodes += int(ended)
            m.stream_return += out.reward
            m.stream_successes += int(out.success)
        if shadow:
            _add(model, np.array([k for k, *_ in shadow]), obs, [(a, r, o) for _, a, r, o in shadow])
        _add(model, everyone, obs, executed)
        if i + 1 > lc.learning_starts and (i + 1) % lc.train_freq == 0:
            model.train(gradient_steps=lc.gradient_steps, batch_size=lc.batch_size)
        for k, m in enumerate(members):
            if i + 1 in m.curve_at:
                m.curve.append(_curve_row(m.spec, i + 1, evaluator(m.spec.eval_episodes).evaluate(model.actor(k))))
    if resim:
        resim.close()
    finals = []
    for k, m in enumerate(members):
        finals.append(evaluator(m.spec.eval_episodes).evaluate(model.actor(k)))
        m.curve.append(_curve_row(m.spec, n, finals[-1]))
    for ev in evaluators.values():
        ev.close()
    share = (time.perf_counter() - t0) / len(members)  # a walk's cells share its time
    return [_result(m, log, final, share) for m, final in zip(members, finals, strict=True)], model


def run_cell(spec: CellSpec, log: ReplayLog | None = None, learner: str = DEFAULT_LEARNER) -> tuple[CellResult, Learner]:
    """Replay, retrain and evaluate one cell; returns its result and the trained learner (one member)."""
    results, model = walk_cells([spec], log, learner)
    return results[0], model


def _add(model: Learner, members: np.ndarray, obs: np.ndarray,
         rows: Sequence[tuple[np.ndarray, float, _Outcome]]) -> None:
    """One transition (action, reward, outcome) per listed member, all from the step's observation."""
    model.add(members, np.tile(obs, (len(members), 1)), np.stack([o.next_obs for _, _, o in rows]),
              np.stack([a for a, _, _ in rows]), np.asarray([r for _, r, _ in rows], dtype=np.float64),
              np.array([o.terminated for _, _, o in rows]), np.array([o.truncated for _, _, o in rows]))


def _result(m: _Member, log: ReplayLog, final: EvalResult, wall_time: float) -> CellResult:
    spec, cfg, lc, n = m.spec, log.config, log.config.learner, log.steps
    nq = len(m.queries)
    costs = budget_metrics(m.stream_return, nq, m.stream_successes, m.episodes, n, cfg.env.max_attempts,
                           lc.query_cost)
    row = {
        "policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "causal": is_causal(spec.policy),
        "log_run_id": log.run.manifest.run_id, "steps": n, "episodes": m.episodes,
        "success_rate": final.success_rate, "first_attempt_success": final.first_attempt_success,
        "final_dist_median": final.final_dist_median, "final_dist_mad": final.final_dist_mad,
        "queries_used": nq, "budget_queries": m.budget, **dataclasses.asdict(costs),
        "stream_successes": m.stream_successes, "query_cost": lc.query_cost,
        "sparq_cooldown": m.qc.cooldown if spec.policy == "sparq" else -1,
        "action_gap": m.gap_sum / m.gap_steps if m.gap_steps else math.nan,
        "wall_time": wall_time,
    }
    return CellResult(row, m.queries, m.curve, m.reasons)


def _curve_row(spec: CellSpec, step: int, result: EvalResult) -> dict[str, Any]:
    return {"policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "step": step,
            **dataclasses.asdict(result)}
