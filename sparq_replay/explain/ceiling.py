"""A placement ceiling that is measured, not assumed: a search over which B steps of a log get the labels.

``hindsight`` (the B largest logged gains) is no ceiling here: it trails random at 10 % and 20 %. This module
searches instead. A placement is drawn from a distribution over the log's steps that weighs each step by its
time bin (tenth of training) and its workspace bin (3 x 3 over the observed cube position):
p(step) ∝ exp(θ_time[bin] + θ_space[bin]), B steps without replacement among those the teacher answered. The
cross-entropy method moves θ: each generation draws ``population`` placements, trains each as a replay cell
(one SAC seed for all candidates: common random numbers, so candidates differ by placement only), keeps the
``elite`` best and refits θ's mean and spread to them.

The winner of a noisy search is flattered by the noise that made it win, so its value is measured again: the
best candidate's placement and the final mean's placement, each on ``check_seeds`` fresh SAC seeds, paired with
``random`` on the same seeds. Those paired differences are the reported ceiling; the search's own numbers are
kept only to show its path. Like hindsight, the result is not achievable online (which steps to ask was chosen
from how the cells turned out) and is drawn and labelled as such.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from sparq_replay.config import DEFAULT_EVAL_EPISODES, fields_of
from sparq_replay.errors import InputError
from sparq_replay.log.atomic import write_json
from sparq_replay.log.integrity import FolderRecords
from sparq_replay.querying.gate import budget_queries
from sparq_replay.querying.offline import PLACEMENT
from sparq_replay.replay.cell import CellResult, CellSpec
from sparq_replay.replay.frontier import validate_budgets
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import judge, mean_ci

TIME_BINS = 10
SPACE_BINS = 3


@dataclass(frozen=True)
class CeilingSettings:
    """How a search searches (every field has its default)."""

    population: int = 16
    elite: int = 4
    generations: int = 5
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    smoothing: float = 0.7
    """Weight of the elites in each refit of θ's mean and spread (the rest stays from the previous one)."""
    init_sd: float = 1.0


@dataclass(frozen=True, kw_only=True)
class CeilingPlan(CeilingSettings):
    """Everything that decides a search's result: its settings on one log and budget (keywords only)."""

    log: str
    budget_pct: float
    search_seed: int
    """The SAC seed every search candidate trains with."""
    check_seeds: tuple[int, ...]
    """Fresh SAC seeds on which the winner, the final mean and random are measured again."""

    @classmethod
    def for_log(cls, log_dir: Path, log: ReplayLog, budget_pct: float, check_seeds: int = 5,
                settings: CeilingSettings | None = None) -> CeilingPlan:
        """The search of a log at one budget: check seeds as a frontier's (the log's seed on), the search seed
        apart from them (the log's seed + 1000)."""
        first = log.run.manifest.seed
        return cls(log=str(Path(log_dir).resolve()), budget_pct=budget_pct, search_seed=first + 1000,
                   check_seeds=tuple(first + k for k in range(check_seeds)), **fields_of(settings or CeilingSettings()))

    def __post_init__(self) -> None:
        if not 0 < self.elite < self.population:
            raise InputError(f"elite must be in [1, population), got {self.elite} of {self.population}")
        if self.generations < 1 or not self.check_seeds or self.search_seed in self.check_seeds:
            raise InputError("generations must be >= 1 and the check seeds non-empty and apart from the search seed")


def bins(log: ReplayLog) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step: time bin, workspace bin, and whether the teacher answered (only those can be placed)."""
    n = log.steps
    time_bin = np.minimum(np.arange(n) * TIME_BINS // n, TIME_BINS - 1)
    gx = np.clip(((log.obs[:, 0] + 1) / 2 * SPACE_BINS).astype(int), 0, SPACE_BINS - 1)
    gy = np.clip(((log.obs[:, 1] + 1) / 2 * SPACE_BINS).astype(int), 0, SPACE_BINS - 1)
    return time_bin, gx * SPACE_BINS + gy, ~log.abstained


def draw(theta: np.ndarray, time_bin: np.ndarray, space_bin: np.ndarray, eligible: np.ndarray, budget_queries: int,
         rng: np.random.Generator) -> tuple[int, ...]:
    """B steps drawn without replacement with p(step) ∝ exp(θ_time + θ_space), among the eligible steps."""
    idx = np.flatnonzero(eligible)
    logits = theta[time_bin[idx]] + theta[TIME_BINS + space_bin[idx]]
    p = np.exp(logits - logits.max())
    p /= p.sum()
    k = min(budget_queries, len(idx))
    return tuple(int(i) for i in np.sort(rng.choice(idx, size=k, replace=False, p=p)))


class _Cells:
    """Finished cells of a search, one JSON file each (atomic), so that a rerun resumes where it stopped."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder / "cells"
        self.folder.mkdir(parents=True, exist_ok=True)

    def run(self, specs: list[CellSpec], runner: CellRunner) -> list[JsonObject]:
        todo = [s for s in specs if not (self.folder / f"{s.cell_id}.json").exists()]

        def done(spec: CellSpec, result: CellResult) -> None:
            write_json(self.folder / f"{spec.cell_id}.json", {**result.row, "placement": list(spec.placement)})

        if todo:
            runner.run(todo, done)
        return [json.loads((self.folder / f"{s.cell_id}.json").read_text()) for s in specs]


@dataclass(frozen=True)
class CeilingResult:
    """What a search found: the re-measured differences against random and the pattern of the placement."""

    budget_pct: float
    labels: int
    random: tuple[float, float, float]
    best_minus_random: tuple[float, float, float]
    mean_minus_random: tuple[float, float, float]
    search_best: float
    cells: int
    seeds: int
    """Fresh SAC seeds of the re-measurement."""
    time_share: list[float]
    """Share of the best placement's labels per tenth of training."""
    space_share: list[float]
    """Share of the best placement's labels per workspace bin, over the share of eligible steps there (1 = as
    random would place them)."""
    space_ratio: list[float]
    history: list[dict[str, Any]]

    def sentence(self) -> str:
        best, mean = judge(*self.best_minus_random), judge(*self.mean_minus_random)
        early = sum(self.time_share[: TIME_BINS // 2])
        peak = int(np.argmax(self.space_ratio))
        return (f"At {self.budget_pct:g} % ({self.labels} labels), the searched placement (non-causal) re-measured on "
                f"{self.seeds} fresh SAC seeds, paired with random: "
                f"{best.text('the best candidate', 'random')}; {mean.text('the final mean placement', 'random')}; "
                f"random itself {self.random[0]:.2f}. The search's own best was {self.search_best:.2f} (flattered by "
                f"selection). Cost: {self.cells} cells. The best placement puts {100 * early:.0f} % of its labels in "
                f"the first half of training, and over-weights workspace bin {peak} by {self.space_ratio[peak]:.1f}x.")


def search(plan: CeilingPlan, log: ReplayLog, runner: CellRunner, folder: Path,
           progress: Callable[[str, int, int], None] | None = None) -> CeilingResult:
    """Run (or resume) the cross-entropy search and the re-measurement; write the tables under ``folder``."""
    folder = Path(folder)
    cells = _Cells(folder)
    budget = budget_queries(plan.budget_pct, log.steps)
    time_bin, space_bin, eligible = bins(log)
    total = plan.population * plan.generations + 3 * len(plan.check_seeds)
    searched = _cross_entropy(plan, cells, runner, (time_bin, space_bin, eligible), budget, progress, total)
    mu, best, history = searched
    mean_draw = draw(mu, time_bin, space_bin, eligible, budget, np.random.default_rng([plan.search_seed, 10**6]))
    check = [*(_placement_cell(plan, s, best[1]) for s in plan.check_seeds),
             *(_placement_cell(plan, s, mean_draw) for s in plan.check_seeds),
             *(CellSpec("random", plan.budget_pct, s, plan.log, curve_points=1, eval_episodes=plan.eval_episodes)
               for s in plan.check_seeds)]
    rows = cells.run(check, runner)
    n = len(plan.check_seeds)
    best_s, mean_s, random_s = ([r["success_rate"] for r in rows[i * n:(i + 1) * n]] for i in range(3))
    if progress:
        progress(f"ceiling {plan.budget_pct:g} %", total, total)
    time_share, space_share, ratio = _shares(np.asarray(best[1], dtype=np.int64), time_bin, space_bin, eligible)
    result = CeilingResult(
        plan.budget_pct, budget, mean_ci(random_s), mean_ci([b - r for b, r in zip(best_s, random_s, strict=True)]),
        mean_ci([m - r for m, r in zip(mean_s, random_s, strict=True)]), best[0], total, n,
        time_share, space_share, ratio, history)
    _write(folder, plan, result, {"best": best_s, "final_mean": mean_s, "random": random_s})
    return result


def _placement_cell(plan: CeilingPlan, seed: int, steps: tuple[int, ...]) -> CellSpec:
    """The cell that queries exactly ``steps`` (a placement) at the plan's budget."""
    return CellSpec(PLACEMENT, plan.budget_pct, seed, plan.log, curve_points=1, eval_episodes=plan.eval_episodes,
                    placement=steps)


def _cross_entropy(plan: CeilingPlan, cells: _Cells, runner: CellRunner,
                   binned: tuple[np.ndarray, np.ndarray, np.ndarray], budget: int,
                   progress: Callable[[str, int, int], None] | None, total: int,
                   ) -> tuple[np.ndarray, tuple[float, tuple[int, ...]], list[dict[str, Any]]]:
    """The generations of the search: the final mean, the best placement seen (its success and steps), and
    every candidate's row."""
    time_bin, space_bin, eligible = binned
    dim = TIME_BINS + SPACE_BINS * SPACE_BINS
    rng = np.random.default_rng([plan.search_seed, round(plan.budget_pct * 1000)])
    mu, sd = np.zeros(dim), np.full(dim, plan.init_sd)
    history: list[dict[str, Any]] = []
    best: tuple[float, tuple[int, ...]] = (-math.inf, ())
    for g in range(plan.generations):
        thetas = mu + sd * rng.standard_normal((plan.population, dim))
        draws = [draw(t, time_bin, space_bin, eligible, budget, np.random.default_rng([plan.search_seed, g, k]))
                 for k, t in enumerate(thetas)]
        rows = cells.run([_placement_cell(plan, plan.search_seed, d) for d in draws], runner)
        success = np.array([r["success_rate"] for r in rows])
        for k, s in enumerate(success):
            history.append({"generation": g, "candidate": k, "success_rate": float(s),
                            "theta": [float(v) for v in thetas[k]]})
            if s > best[0]:
                best = (float(s), draws[k])
        elites = thetas[np.argsort(-success, kind="stable")[: plan.elite]]
        mu = plan.smoothing * elites.mean(axis=0) + (1 - plan.smoothing) * mu
        sd = plan.smoothing * elites.std(axis=0) + (1 - plan.smoothing) * sd
        if progress:
            progress(f"ceiling {plan.budget_pct:g} %", (g + 1) * plan.population, total)
    return mu, best, history


def _shares(chosen: np.ndarray, time_bin: np.ndarray, space_bin: np.ndarray, eligible: np.ndarray,
            ) -> tuple[list[float], list[float], list[float]]:
    """Where a placement's queries fall: its share per time bin, per space bin, and the space share over the
    eligible steps' own share (1: no preference)."""
    time_share = np.bincount(time_bin[chosen], minlength=TIME_BINS) / max(1, len(chosen))
    space_share = np.bincount(space_bin[chosen], minlength=SPACE_BINS ** 2) / max(1, len(chosen))
    base = np.bincount(space_bin[eligible], minlength=SPACE_BINS ** 2) / max(1, int(eligible.sum()))
    ratio = np.where(base > 0, space_share / np.where(base > 0, base, 1), 0.0)
    return [float(v) for v in time_share], [float(v) for v in space_share], [float(v) for v in ratio]


def _write(folder: Path, plan: CeilingPlan, result: CeilingResult, checked: dict[str, list[float]]) -> None:
    """The search's tables: every candidate, the re-measured checks, and the result as JSON."""
    records = FolderRecords(folder)
    records.write(folder / "candidates.parquet", pa.Table.from_pylist(result.history))
    records.write(folder / "check.parquet", pa.Table.from_pylist(
        [{"placement": which, "seed": s, "success_rate": v} for which, values in checked.items()
         for s, v in zip(plan.check_seeds, values, strict=True)]))
    write_json(folder / "ceiling.json", {"plan": dataclasses.asdict(plan), "sentence": result.sentence(),
                                         **{k: v for k, v in dataclasses.asdict(result).items() if k != "history"}})


def default_folder(run_id: str, budget_pct: float, root: Path = Path("results")) -> Path:
    """Where the search of run ``run_id`` at one budget goes unless told otherwise."""
    return root / f"ceiling-{run_id}" / f"b{budget_pct:g}"


def plan_ceilings(log: Path | None, runs_root: Path, results: Path, out: Path | None, budgets: tuple[float, ...],
                  check_seeds: int, settings: CeilingSettings | None = None
                  ) -> tuple[list[tuple[CeilingPlan, Path]], ReplayLog]:
    """What ``sparq-replay ceiling`` asks, checked: one search per budget and its folder (``out/b<budget>``, or
    ``ceiling-<log run>/b<budget>`` under ``results``), and the log."""
    validate_budgets(budgets)
    log_dir, replay_log = resolve_log(log, runs_root)
    run_id = replay_log.run.manifest.run_id
    plans = [CeilingPlan.for_log(log_dir, replay_log, b, check_seeds, settings) for b in budgets]
    return [(p, Path(out) / f"b{p.budget_pct:g}" if out else default_folder(run_id, p.budget_pct, results))
            for p in plans], replay_log
