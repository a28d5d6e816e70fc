"""Deterministic evaluation of a policy on the fixed held-out cube set (shared by collect and replay)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sparq_replay.config import EnvConfig, EvalConfig
from sparq_replay.sim.tasks import make_env

#: Episodes of the held-out set come from spawn stream 1; training uses stream 0.
EVAL_STREAM = 1


@dataclass(frozen=True)
class EvalResult:
    """One evaluation on the held-out set."""

    episodes: int
    success_rate: float
    first_attempt_success: float
    mean_attempts: float
    mean_return: float
    final_dist_median: float
    final_dist_mad: float


class Evaluator:
    """Runs full episodes (up to ``max_attempts``) of a deterministic policy on held-out cubes 0..n-1."""

    def __init__(self, env_config: EnvConfig, eval_config: EvalConfig, gamma: float) -> None:
        self.n = eval_config.episodes
        self.env = make_env(env_config, gamma, seed=eval_config.seed, stream=EVAL_STREAM)

    def evaluate(self, act: Callable[[np.ndarray], np.ndarray]) -> EvalResult:
        """Evaluate ``act`` (observation -> action, deterministic)."""
        successes, first, attempts, returns, dists = [], [], [], [], []
        for k in range(self.n):
            obs, _ = self.env.reset(options={"episode": k})
            total, n, done, info = 0.0, 0, False, {}
            while not done:
                obs, reward, terminated, truncated, info = self.env.step(act(obs))
                total += reward
                n += 1
                done = terminated or truncated
            successes.append(bool(info["success"]))
            first.append(bool(info["success"]) and n == 1)
            attempts.append(n)
            returns.append(total)
            dists.append(float(info["dist"]))
        d = np.asarray(dists)
        median = float(np.median(d))
        return EvalResult(
            episodes=self.n, success_rate=float(np.mean(successes)), first_attempt_success=float(np.mean(first)),
            mean_attempts=float(np.mean(attempts)), mean_return=float(np.mean(returns)),
            final_dist_median=median, final_dist_mad=float(np.median(np.abs(d - median))),
        )

    def close(self) -> None:
        self.env.close()
