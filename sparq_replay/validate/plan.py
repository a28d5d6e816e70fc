"""What a validation computes: online ground-truth runs and replay cells of the same policies, budgets and seeds.

A replay cell of seed s learns on the log's cube sequence with SAC seed s. Two kinds of online run answer two
questions:

* ``log`` cubes: online runs of SAC seed s on the log's own cube sequence (``cube_seed`` = the log's): like with
  like, so a cell and its online run differ only in what the replay takes from the log;
* ``fresh`` cubes: online runs of SAC seed s on cube sequence s (never the log's): what a user wants predicted.

Every online run uses :func:`~sparq_replay.querying.tuning.query_config_for`, the rule the replay's cells use,
and logs its executed branch only (``log.dense = false``): it is ground truth, never replayed. Its evaluations
run every ``eval.every`` steps on the log's held-out cubes; the cells evaluate at the same steps.

Layout of a validation folder::

    validation.json                 what was asked
    online/<cubes>/b<budget>/<run>/  the online runs (resumable collect runs)
    replay-<mode>/                  a frontier results folder per replay mode (resumable cells)
    validation.parquet              one row per (source, policy, budget, seed): final and steadier outcome
    curves.parquet, summary.parquet, ranks.parquet, decomposition.parquet, report.html/.md, figures/
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from sparq_replay.config import CampaignConfig, ConfigError, cube_seed_of, fields_of, safe_name
from sparq_replay.errors import SparqError
from sparq_replay.online.runs import OnlineRun, online_config
from sparq_replay.querying.registry import reads_progress, require_online
from sparq_replay.replay.frontier import MIN_ATTEMPT_DRAWS, RESULTS_ROOT, FrontierPlan, resolve_seeds
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.replay.terms import DEFAULT_ATTEMPT_DRAWS, ReplayMode
from sparq_replay.rows import JsonObject

CUBES = ("log", "fresh")
DEFAULT_POLICIES = ("random", "always", "sparq")


class ValidationError(SparqError):
    """A validation cannot be planned as asked; the message names the problem in one line."""


@dataclass(frozen=True)
class ValidationSettings:
    """What a validation is asked beside its policies, budgets and seeds (every field has its default)."""

    cubes: tuple[str, ...] = CUBES
    replays: tuple[ReplayMode, ...] = (ReplayMode.CHAIN, ReplayMode.LOGGED)
    sparq_tuning: str = "rate"
    last_k: int = 3
    """The steadier outcome: mean held-out success over the last k evaluations (the final one included)."""
    fresh_seeds: int = 0
    """Online runs on fresh cubes for the first this many seeds only (0: every seed)."""
    fresh_budgets: tuple[float, ...] = ()
    """Online runs on fresh cubes at these budgets only (empty: every budget)."""
    attempt_draws: int = DEFAULT_ATTEMPT_DRAWS
    """The physics draws the chain's attempt model is fitted on (the chain's cells only)."""


@dataclass(frozen=True, kw_only=True)
class ValidationPlan(ValidationSettings):
    """The online runs and replay cells of one validation: its settings on one log (keywords only)."""

    log: str
    log_run_id: str
    log_cube_seed: int
    policies: tuple[str, ...]
    budgets: tuple[float, ...]
    seeds: tuple[int, ...]

    @classmethod
    def for_log(cls, log_dir: Path, log: ReplayLog, policies: tuple[str, ...], budgets: tuple[float, ...],
                seeds: int | tuple[int, ...], settings: ValidationSettings = ValidationSettings()) -> ValidationPlan:
        """The seeds given, or that many: s0 + 1, ..., s0 + N from the log's seed s0, so that no fresh cube
        sequence is the log's."""
        manifest = log.run.manifest
        plan = cls(log=str(Path(log_dir).resolve()), log_run_id=manifest.run_id,
                   log_cube_seed=cube_seed_of(log.config, manifest.seed), policies=policies, budgets=budgets,
                   seeds=resolve_seeds(manifest.seed + 1, seeds), **fields_of(settings))
        return plan.check(log)

    def check(self, log: ReplayLog) -> ValidationPlan:
        for p in self.policies:
            require_online(p)
        if not self.policies or not self.budgets or not self.seeds:
            raise ValidationError("give at least one policy, budget and seed")
        bad = [c for c in self.cubes if c not in CUBES] + [r for r in self.replays if r not in set(ReplayMode)]
        if bad:
            raise ValidationError(f"unknown cubes or replay mode {bad[0]!r} (cubes: {', '.join(CUBES)}; replay: "
                                  f"{', '.join(ReplayMode)})")
        if not self.cubes or not self.replays:
            raise ValidationError("give at least one kind of cubes and one replay mode")
        if "fresh" in self.cubes and self.log_cube_seed in self.seeds:
            raise ValidationError(f"seed {self.log_cube_seed} is the log's cube seed: its 'fresh' cubes would be "
                                  "the log's; choose other seeds")
        if any(b not in self.budgets for b in self.fresh_budgets):
            raise ValidationError(f"fresh budgets {list(self.fresh_budgets)} must be among the budgets {list(self.budgets)}")
        if self.last_k < 1 or self.fresh_seeds < 0:
            raise ValidationError(f"last k must be >= 1 and fresh seeds >= 0, got {self.last_k}, {self.fresh_seeds}")
        object.__setattr__(self, "replays", tuple(ReplayMode(r) for r in self.replays))
        if self.attempt_draws < MIN_ATTEMPT_DRAWS:
            raise ValidationError(f"attempt draws must be at least {MIN_ATTEMPT_DRAWS}, got {self.attempt_draws}")
        if self.attempt_draws != DEFAULT_ATTEMPT_DRAWS and ReplayMode.CHAIN not in self.replays:
            raise ValidationError("attempt draws are the chain's attempt model's: add 'chain' to the replays or "
                                  "leave them out")
        for mode in self.replays:
            mode.check(log)
        return self

    def settings(self) -> JsonObject:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def eval_points(self, log: ReplayLog) -> int:
        """Evaluations per cell, so that a cell evaluates at the steps its online runs do."""
        return max(1, round(log.steps / log.config.eval.every))

    def online_config(self, log: ReplayLog, cubes: str, budget_pct: float, policy: str, seed: int) -> CampaignConfig:
        """An online run's campaign: the log's, with the policy at the budget, the cubes, and a sparse log."""
        try:
            return online_config(log.config, log.steps, self.log_cube_seed if cubes == "log" else -1, budget_pct, policy,
                                 seed, self.sparq_tuning)
        except ConfigError as err:
            raise ValidationError(str(err)) from err

    def online_runs(self, log: ReplayLog, folder: Path) -> list[OnlineRun]:
        out = []
        for cubes in self.cubes:
            seeds = self.seeds[: self.fresh_seeds] if cubes == "fresh" and self.fresh_seeds else self.seeds
            budgets = self.fresh_budgets if cubes == "fresh" and self.fresh_budgets else self.budgets
            for b in budgets:
                where = Path(folder) / "online" / cubes / safe_name(f"b{b:g}")
                for p in self.policies:
                    for s in seeds:
                        out.append(OnlineRun(cubes, p, b, s, where, self.online_config(log, cubes, b, p, s)))
        return out

    def frontier_plan(self, log: ReplayLog, replay: ReplayMode) -> FrontierPlan:
        """The replay cells of one mode, evaluated where the online runs are. ``own-actions`` differs from ``own``
        only for a policy that reads the progress statistics, so it is planned for those alone."""
        alone = replay is ReplayMode.OWN_ACTIONS
        policies = tuple(p for p in self.policies if reads_progress(p)) if alone else self.policies
        return FrontierPlan(self.log, self.budgets, policies, self.seeds, curve_points=self.eval_points(log),
                            eval_episodes=log.config.eval.episodes, sparq_tuning=self.sparq_tuning, replay=replay,
                            attempt_draws=self.attempt_draws if replay is ReplayMode.CHAIN else DEFAULT_ATTEMPT_DRAWS)


def default_folder(run_id: str, root: Path = RESULTS_ROOT) -> Path:
    """Where a validation of run ``run_id`` goes unless told otherwise."""
    return Path(root) / f"validate-{run_id}"
