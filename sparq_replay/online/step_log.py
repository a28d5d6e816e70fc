"""What one online step and one episode write to a run's log: the typed hand-off of a step (what the gate decided
before the env step) and the ``steps`` and ``episodes`` rows built from it (``log/schema.py`` names the columns).

The collector's loop (``collect.py``) decides and executes; this module only says what is recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sparq_replay.learners.gated_sac import StepRewards
from sparq_replay.querying.base import Decision, StepContext
from sparq_replay.rows import Row
from sparq_replay.sim.env import AttemptOutcome, AttemptState
from sparq_replay.sim.oracle import GroundTruth

Branch = Literal["learner", "oracle"]


@dataclass(frozen=True)
class StepChoice:
    """What one step decided before its env step: handed from the session's ``choose`` to its ``store``."""

    ctx: StepContext
    decision: Decision
    truth: GroundTruth
    state: AttemptState
    """The pre-attempt state both branches start from."""
    proposal: np.ndarray
    answer: np.ndarray | None
    """The oracle's answer (None: it abstained)."""
    oracle_executes: bool
    simulated: bool
    """Whether the other branch is simulated (a dense log, and an action to simulate)."""
    source: Literal["policy", "uniform"]
    """Where the proposal came from: the actor, or SB3's uniform warm-up."""

    @property
    def executed(self) -> np.ndarray:
        return self.answer if self.oracle_executes and self.answer is not None else self.proposal

    @property
    def executed_branch(self) -> Branch:
        return "oracle" if self.oracle_executes else "learner"

    @property
    def other(self) -> tuple[Branch, np.ndarray | None]:
        """The branch that did not run and its action (the proposal, or the oracle's answer)."""
        return ("learner", self.proposal) if self.oracle_executes else ("oracle", self.answer)


def branch_columns(prefix: Branch, action: np.ndarray | None, out: AttemptOutcome | None) -> Row:
    """One branch's columns (``learner_*`` or ``oracle_*``); NaN and nulls where it has no outcome (an abstaining
    teacher, or the unsimulated branch of a sparse log)."""
    nan = math.nan
    if out is None or action is None:
        ax, ay = (nan, nan) if action is None else (float(action[0]), float(action[1]))
        return {f"{prefix}_ax": ax, f"{prefix}_ay": ay, f"{prefix}_reward": nan, f"{prefix}_success": None,
                f"{prefix}_dist": nan, f"{prefix}_terminated": None, f"{prefix}_truncated": None,
                f"{prefix}_next_obs_x": nan, f"{prefix}_next_obs_y": nan}
    return {f"{prefix}_ax": float(action[0]), f"{prefix}_ay": float(action[1]), f"{prefix}_reward": out.reward,
            f"{prefix}_success": out.success, f"{prefix}_dist": out.dist, f"{prefix}_terminated": out.terminated,
            f"{prefix}_truncated": out.truncated, f"{prefix}_next_obs_x": float(out.obs[0]),
            f"{prefix}_next_obs_y": float(out.obs[1])}


def step_row(run: tuple[str, str, int], choice: StepChoice, executed: AttemptOutcome, rewards: StepRewards,
             budget_remaining: int, wall_time: float) -> Row:
    """The ``steps`` row of one step, the executed branch filled in; the other branch's columns are added when its
    simulation comes back (:func:`branch_columns`). ``run``: (run id, policy, seed)."""
    ctx, decision, state = choice.ctx, choice.decision, choice.state
    learner_out, oracle_out = (None, executed) if choice.oracle_executes else (executed, None)
    run_id, policy, seed = run
    return {
        "run_id": run_id, "policy": policy, "seed": seed, "step": ctx.step,
        "episode": ctx.episode, "t": ctx.t, "obs_x": ctx.obs[0], "obs_y": ctx.obs[1],
        "cube_x": choice.truth.cube_xy[0], "cube_y": choice.truth.cube_xy[1], "cube_yaw": state.cube_pose[2],
        "aim_x": state.aim[0], "aim_y": state.aim[1], "proposal_source": choice.source,
        **branch_columns("learner", choice.proposal, learner_out),
        "oracle_abstained": choice.answer is None,
        **branch_columns("oracle", choice.answer, oracle_out),
        "queried": decision.query, "executed": choice.executed_branch,
        "gate_reason": decision.reason, "f": rewards.f, "reward_eff": rewards.reward_eff,
        "reward_shadow": rewards.reward_shadow, "budget_remaining": budget_remaining, "cooldown": decision.cooldown,
        "progress_j": ctx.progress.j, "progress_delta_j": ctx.progress.delta_j,
        "progress_best_j": ctx.progress.best_j,
        "steps_since_improvement": ctx.progress.steps_since_improvement,
        "q_min": ctx.diagnostics.q_min, "q_gap": ctx.diagnostics.q_gap, "log_prob": ctx.diagnostics.log_prob,
        "ent_coef": ctx.diagnostics.ent_coef, "wall_time": wall_time,
    }


@dataclass
class EpisodeAccumulator:
    """The running totals of the current episode, written as one ``episodes`` row when it ends."""

    start: int | None = None
    """First step of the episode (None before its first step)."""
    length: int = 0
    ret: float = 0.0
    """Sum of the executed branch's env rewards r."""
    ret_eff: float = 0.0
    """Sum of r_eff."""
    queries: int = 0

    @classmethod
    def restore(cls, saved: EpisodeAccumulator | dict[str, Any]) -> EpisodeAccumulator:
        """From a checkpoint (an older checkpoint holds a plain dict with these keys)."""
        return saved if isinstance(saved, cls) else cls(**saved)  # type: ignore[arg-type]

    def add(self, row: dict[str, Any]) -> None:
        """Count one step's row (its executed branch only)."""
        if self.start is None:
            self.start = row["step"]
        self.length += 1
        self.ret += row[f"{row['executed']}_reward"]
        self.ret_eff += row["reward_eff"]
        self.queries += int(row["queried"])

    def episode_row(self, last: dict[str, Any], success: bool) -> Row:
        """The ``episodes`` row of the episode whose last step's row is ``last``."""
        return {
            "run_id": last["run_id"], "policy": last["policy"], "seed": last["seed"], "episode": last["episode"],
            "start_step": self.start, "length": self.length, "success": success, "return_env": self.ret,
            "return_eff": self.ret_eff, "queries": self.queries, "final_dist": last[f"{last['executed']}_dist"],
            "cube_x": last["cube_x"], "cube_y": last["cube_y"],
        }
