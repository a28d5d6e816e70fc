"""One replay cell (policy, budget b %, seed): replay the log under the policy, retrain SAC, evaluate.

The same policy objects and the same :class:`~sparq_replay.querying.QueryGate` as ``collect`` run here, fed
the same typed context, built from the replay stream: the observation and the logged learner's proposal,
the *counterfactual* learner's own critic diagnostics at that state, and progress statistics from the
counterfactual stream (a queried step counts the oracle branch's outcome). A fresh SAC with the log's own
learner config, seeded by the cell, learns from the stream on the online schedule.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.logger import configure

from sparq_replay.config import QueryConfig
from sparq_replay.evaluate import EvalResult, Evaluator
from sparq_replay.learner import GatedSAC, sac_kwargs, step_rewards
from sparq_replay.metrics import budget_metrics
from sparq_replay.querying import QueryGate, make_policy
from sparq_replay.querying.gate import budget_queries
from sparq_replay.querying.progress import ProgressTracker
from sparq_replay.querying.registry import is_causal
from sparq_replay.replay.stream import ReplayLog, load_replay_log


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

    @property
    def cell_id(self) -> str:
        """Stable folder name of the cell."""
        return re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{self.policy}-b{self.budget_pct:g}-s{self.seed}")


@dataclass(frozen=True)
class CellResult:
    """A finished cell: its frontier row, its chosen steps, its evaluation curve."""

    row: dict[str, Any]
    queries: list[int]
    curve: list[dict[str, Any]]
    reasons: list[str] = dataclasses.field(default_factory=list)
    """The policy's stated reason for each query (e.g. SPARQ's 'worsening' or 'stagnation')."""


def sparq_cooldown_for(budget_pct: float) -> int:
    """The paper's tuning rule: pick C so that the query rate tracks b. While stagnant SPARQ queries every
    C + 1 steps, so C = round(100 / b) - 1."""
    return max(0, round(100.0 / budget_pct) - 1) if budget_pct > 0 else 0


def cell_query_config(base: QueryConfig, spec: CellSpec) -> QueryConfig:
    """The log's query parameters with the cell's budget (random's p = b / 100; SPARQ's C tuned if asked)."""
    changes: dict[str, Any] = {"budget_pct": spec.budget_pct, "random_p": min(1.0, spec.budget_pct / 100.0)}
    if spec.sparq_tuning == "rate":
        changes["cooldown"] = sparq_cooldown_for(spec.budget_pct)
    return dataclasses.replace(base, **changes)


@cache
def _cached_log(path: str) -> ReplayLog:
    """One load per worker process: every cell of a frontier reads the same log."""
    return load_replay_log(Path(path))


def _add(model: GatedSAC, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: float,
         terminated: bool, truncated: bool) -> None:
    done = terminated or truncated
    model.replay_buffer.add(obs[None, :], next_obs[None, :], np.asarray(action, dtype=np.float32)[None, :],
                            np.array([reward], dtype=np.float32), np.array([done]),
                            [{"TimeLimit.truncated": truncated and not terminated}])


def run_cell(spec: CellSpec, log: ReplayLog | None = None) -> tuple[CellResult, GatedSAC]:
    """Replay, retrain and evaluate one cell; returns its result and the trained model."""
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    log = log or _cached_log(spec.log)
    cfg, lc, n = log.config, log.config.learner, log.steps
    qc = cell_query_config(cfg.query, spec)
    budget = budget_queries(spec.budget_pct, n)
    policy = make_policy(spec.policy, qc)
    if hasattr(policy, "prepare"):
        policy.prepare(log.gain(), budget)
    gate = QueryGate(policy, budget, n, ProgressTracker(qc.progress, qc.window),
                     np.random.default_rng(np.random.SeedSequence([spec.seed, 11])))
    evaluator = Evaluator(cfg.env, dataclasses.replace(cfg.eval, episodes=spec.eval_episodes), lc.gamma)
    model = GatedSAC("MlpPolicy", evaluator.env, seed=spec.seed, verbose=0, device="cpu", **sac_kwargs(lc))
    model.set_logger(configure(None, []))
    act = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731
    curve_at = {round(n * k / spec.curve_points) for k in range(1, spec.curve_points)}
    over = log.episode_over()
    queries: list[int] = []
    reasons: list[str] = []
    curve: list[dict[str, Any]] = []
    stream_return, stream_successes = 0.0, 0
    for i in range(n):
        obs, proposal = log.obs[i], log.learner.action[i]
        ctx = gate.context(i, int(log.episode[i]), int(log.t[i]), obs, proposal, model.diagnostics(obs, proposal))
        decision = gate.decide(ctx)
        oracle_exec = decision.query and not log.abstained[i]
        b = log.oracle if oracle_exec else log.learner
        reward = float(b.reward[i])
        if decision.query:
            queries.append(i)
            reasons.append(decision.reason)
        sr = step_rewards(reward, decision.query, oracle_exec, proposal, log.oracle.action[i], lc)
        if not math.isnan(sr.reward_shadow):  # the shadow first, as SB3 stores it online
            _add(model, obs, b.next_obs[i], proposal, sr.reward_shadow, b.terminated[i], b.truncated[i])
        _add(model, obs, b.next_obs[i], b.action[i], sr.reward_eff, b.terminated[i], b.truncated[i])
        gate.observe(reward, float(b.dist[i]), bool(over[i]))
        stream_return += reward
        stream_successes += int(b.success[i])
        model.num_timesteps = i + 1
        if i + 1 > lc.learning_starts and (i + 1) % lc.train_freq == 0:
            model.train(gradient_steps=lc.gradient_steps, batch_size=lc.batch_size)
        if i + 1 in curve_at:
            curve.append(_curve_row(spec, i + 1, evaluator.evaluate(act)))
    final = evaluator.evaluate(act)
    evaluator.close()
    curve.append(_curve_row(spec, n, final))
    episodes = log.episodes
    nq = len(queries)
    money = budget_metrics(stream_return, nq, stream_successes, episodes, n, cfg.env.max_attempts, lc.query_cost)
    row = {
        "policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "causal": is_causal(spec.policy),
        "log_run_id": log.run.manifest.run_id, "steps": n, "episodes": episodes,
        "success_rate": final.success_rate, "first_attempt_success": final.first_attempt_success,
        "final_dist_median": final.final_dist_median, "final_dist_mad": final.final_dist_mad,
        "queries_used": nq, "budget_queries": budget, **dataclasses.asdict(money),
        "stream_successes": stream_successes, "query_cost": lc.query_cost,
        "sparq_cooldown": qc.cooldown if spec.policy == "sparq" else -1,
        "wall_time": time.perf_counter() - t0,
    }
    return CellResult(row, queries, curve, reasons), model


def _curve_row(spec: CellSpec, step: int, result: EvalResult) -> dict[str, Any]:
    return {"policy": spec.policy, "budget_pct": spec.budget_pct, "seed": spec.seed, "step": step,
            **dataclasses.asdict(result)}
