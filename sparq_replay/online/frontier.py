"""The frontier online: every cell an online run, seeds added look by look until each verdict is decided.

The question a user asks of a frontier is, at each budget, whether a policy beats random (and by more than the
margin of ``stats.judge``). Here every (policy, budget) cell is a set of online runs of the log's config (the rule
``online.online_config``: the same policy at the same budget as the replay's cell, on the log's cubes or fresh
ones), learner seeds from the log's seed + 1 on. Each verdict is judged on the paired difference of the outcome
(final held-out success, or the mean of the last k evaluations) with random at the same budget, under one of three
designs, each with the intervals valid for it:

* ``group`` (the default): planned looks (e.g. 10, 20, 30, 40 seeds), Lan–DeMets alpha spending, repeated
  confidence intervals (``stats.group_sequential``); a pair stops at the first look whose interval decides it;
* ``fixed``: ``max_seeds`` a cell chosen before any run, one round, the fixed-n t interval;
* ``anytime``: seeds in rounds of ``round_seeds`` from ``first_seeds``, anytime-valid confidence sequences
  (``stats.sequential``), valid however the seeds are added; wide at a few dozen seeds.

Undecided pairs get more seeds (and random at that budget with them) until every verdict is decided or the last
look. Each verdict's interval holds at 95 % on its own (the group design's for every look of a pair at once).

Layout of a folder::

    online-frontier.json          what was asked
    online/<cubes>/b<budget>/<run>/  the online runs (resumable ``collect`` runs; ``validate`` lays its runs out
                                  the same way, so ``--out`` a validation folder reuses its runs)
    runs.parquet                  one row per run: policy, budget, seed, final success, Table 1's metrics
    summary.parquet               per cell, the replay frontier's summary columns (success with its anytime-valid
                                  interval), so that the frontier's tables and chart draw it (``source`` 'online')
    verdicts.parquet              per budget and policy: the paired difference with random, its interval, verdict
    frontier.html/.png/.svg       the chart (written by the command)

The three tables are written again after every round, so an interrupted frontier shows where it stood.

**The replay as a screen** (``screen``): a replay frontier of the same log judges each policy against random on
its own cells; a pair the replay calls worse than random keeps its first seeds and is not grown (its online
verdict stays what those seeds say, and the table marks it screened). A screen saves runs only where the replay
says "worse"; whether it misled is measured by running the unscreened frontier too (``docs/online-frontier.md``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import cube_seed_of, fields_of, safe_name
from sparq_replay.log import lock
from sparq_replay.log.integrity import FolderRecords
from sparq_replay.log.reader import open_run
from sparq_replay.log.record import claim
from sparq_replay.online.runs import OnlineRun, online_config, run_online
from sparq_replay.online.verdicts import UNDECIDED, PairVerdict, ReplayScreen
from sparq_replay.querying.registry import require_online
from sparq_replay.replay.frontier import BUDGET_FREE, RESULTS_ROOT, FrontierError, summarise, validate_budgets
from sparq_replay.replay.stream import ReplayLog, resolve_log
from sparq_replay.stats.designs import Design, default_looks  # noqa: F401 (default_looks re-exported)
from sparq_replay.stats.group_sequential import SPENDINGS, DesignError, GroupDesign, collapses
from sparq_replay.stats.intervals import BASELINE, Verdict, judge, mean_ci, t_interval
from sparq_replay.stats.metrics import budget_metrics
from sparq_replay.stats.outcomes import Outcome
from sparq_replay.stats.sequential import anytime_interval

RECORD = "online-frontier.json"
DESIGNS = tuple(Design)
#: The outcomes a verdict may be judged on (:class:`~sparq_replay.stats.outcomes.Outcome`).
OUTCOMES = tuple(Outcome)


@dataclass(frozen=True)
class OnlineSettings:
    """What an online frontier is asked beside its log, budgets and policies (every field has its default)."""

    first_seeds: int = 3
    round_seeds: int = 2
    max_seeds: int = 20
    cubes: str = "log"
    sparq_tuning: str = "rate"
    screen: str = ""
    """A replay frontier folder of the same log whose 'worse than random' verdicts hold pairs at their first
    seeds (empty: no screen)."""
    design: Design = Design.GROUP
    """How seeds are chosen and pairs read (:class:`~sparq_replay.stats.designs.Design`)."""
    looks: tuple[int, ...] = ()
    """The group design's looks (seed counts, the last is ``max_seeds``); empty: four equal looks up to it."""
    spending: str = "obf"
    """The group design's alpha spending: 'obf' (O'Brien–Fleming type) or 'pocock'."""
    outcome: Outcome = Outcome.LAST4
    """What a verdict is judged on: 'final' (the last held-out evaluation) or 'lastK' (the mean of the last K).
    The default, the mean of the last four, was chosen by measurement (docs/online-frontier.md): on the quick
    log's 60 runs at 10 seeds a pair its paired differences spread least in all four pairs (sd 0.061-0.129
    against 0.107-0.200 for the final evaluation), and the default design's forecast is 138 runs against 185."""


@dataclass(frozen=True, kw_only=True)
class OnlinePlan(OnlineSettings):
    """What an online frontier asks: its settings on one log's budgets and policies (keywords only)."""

    log: str
    log_run_id: str
    budgets: tuple[float, ...]
    policies: tuple[str, ...]
    first_seed: int

    def __post_init__(self) -> None:
        if self.design in set(Design):  # a caller's or a record's string, as the design (check() refuses others)
            object.__setattr__(self, "design", Design(self.design))
        if self.outcome in set(Outcome):
            object.__setattr__(self, "outcome", Outcome(self.outcome))

    def check(self) -> OnlinePlan:
        validate_budgets(self.budgets)
        for p in self.policies:
            require_online(p)
        if BASELINE not in self.policies:
            raise FrontierError(f"the online frontier judges every policy against {BASELINE}: include it in `policy`")
        if not 1 <= self.first_seeds <= self.max_seeds or self.round_seeds < 1:
            raise FrontierError(f"need 1 <= first seeds ({self.first_seeds}) <= max seeds ({self.max_seeds}) and "
                                f"round seeds >= 1 ({self.round_seeds})")
        if self.design not in set(Design):
            raise FrontierError(f"`design` must be one of {', '.join(Design)}, got {self.design!r}")
        if self.outcome not in set(Outcome):
            raise FrontierError(f"`outcome` must be one of {', '.join(Outcome)}, got {self.outcome!r}")
        if self.spending not in SPENDINGS:
            raise FrontierError(f"`spending` must be one of {', '.join(SPENDINGS)}, got {self.spending!r}")
        if self.design.has_planned_looks:
            if self.looks and self.looks[-1] != self.max_seeds:
                raise FrontierError(f"the last look ({self.looks[-1]}) must be `max_seeds` ({self.max_seeds})")
            try:
                self.group_design()
            except DesignError as err:
                raise FrontierError(f"`looks`: {err}") from err
        if self.cubes not in ("log", "fresh"):
            raise FrontierError(f"`cubes` must be 'log' or 'fresh' for the online frontier, got {self.cubes!r}")
        return self

    def cells(self) -> list[tuple[str, float]]:
        """(policy, budget) of every cell; a budget-free policy (no_oracle) has one, at budget 0."""
        return [(p, 0.0) if p in BUDGET_FREE else (p, b) for p in self.policies
                for b in ((0.0,) if p in BUDGET_FREE else self.budgets)]

    def pairs(self) -> list[tuple[str, float, float]]:
        """(policy, its cell's budget, the budget of the random cell it is judged against)."""
        return [(p, 0.0 if p in BUDGET_FREE else b, b) for b in self.budgets for p in self.policies if p != BASELINE]

    def seeds(self, n: int) -> tuple[int, ...]:
        return tuple(self.first_seed + k for k in range(n))

    def planned_looks(self) -> tuple[int, ...]:
        """The seed counts a pair is judged at: the group design's looks, the fixed design's one, the anytime
        design's rounds."""
        return self.design.planned_looks(self.first_seeds, self.round_seeds, self.max_seeds, self.looks)

    def group_design(self) -> GroupDesign:
        return GroupDesign(self.planned_looks(), self.spending)


def plan_online_frontier(log: Path | None, runs_root: Path, budgets: tuple[float, ...], policies: tuple[str, ...],
                         settings: OnlineSettings | None = None) -> tuple[OnlinePlan, ReplayLog]:
    """What ``sparq-replay frontier --online`` asks, checked: the plan and the log whose config it runs."""
    log_dir, replay_log = resolve_log(log, runs_root)
    m = replay_log.run.manifest
    plan = OnlinePlan(log=str(Path(log_dir).resolve()), log_run_id=m.run_id, budgets=budgets, policies=policies,
                      first_seed=m.seed + 1, **fields_of(settings or OnlineSettings())).check()
    replay_screen(plan)  # a screen that cannot be read is refused before any run
    return plan, replay_log


def default_folder(run_id: str, root: Path = RESULTS_ROOT) -> Path:
    return Path(root) / f"online-frontier-{run_id}"


@dataclass(frozen=True)
class OnlineFrontier:
    """What an online frontier found: every run's outcome, every verdict, and what it cost."""

    folder: Path
    runs: list[dict[str, Any]]
    verdicts: list[PairVerdict]
    rounds: int
    design: Design = Design.GROUP

    @property
    def summary(self) -> pa.Table:
        """The online cells in the replay frontier's summary shape (:func:`online_summary`)."""
        return online_summary(self.runs, self.design)

    @property
    def runs_spent(self) -> int:
        return len(self.runs)

    def fixed_cost(self, plan: OnlinePlan) -> int:
        """Runs a fixed design of ``max_seeds`` a cell takes (chosen before any run, it cannot stop early where the
        answer is clear; its fixed-n intervals are narrower, see ``judge_pairs``)."""
        return len(plan.cells()) * plan.max_seeds


def _run_of(plan: OnlinePlan, log: ReplayLog, folder: Path, policy: str, budget_pct: float, seed: int) -> OnlineRun:
    cube_seed = cube_seed_of(log.config, log.run.manifest.seed) if plan.cubes == "log" else -1
    config = online_config(log.config, log.steps, cube_seed, budget_pct, policy, seed, plan.sparq_tuning)
    where = Path(folder).resolve() / "online" / plan.cubes / safe_name(f"b{budget_pct:g}")
    return OnlineRun(plan.cubes, policy, budget_pct, seed, where, config)


def _final(run: OnlineRun) -> dict[str, Any]:
    """One run's row: its last held-out evaluation and Table 1's training-stream columns, defined as for a replay
    cell (the executed branch of every step)."""
    handle = open_run(run.run_dir, require_complete=True)
    evals = sorted(handle.read("evals").to_pylist(), key=lambda e: e["step"])
    steps = handle.read("steps").to_pydict()
    oracle = np.asarray(steps["executed"]) == "oracle"
    queried = np.asarray(steps["queried"], dtype=bool)
    reward = np.where(oracle, steps["oracle_reward"], steps["learner_reward"])
    success = np.where(oracle, steps["oracle_success"], steps["learner_success"])
    config = handle.manifest.config
    costs = budget_metrics(float(reward.sum()), int(queried.sum()), int(success.sum()),
                           len(set(steps["episode"])), len(queried), config["env"]["max_attempts"],
                           config["learner"]["query_cost"])
    last = evals[-1]
    lastk = {f"last{k}_success": float(np.mean([e["success_rate"] for e in evals[-k:]])) for k in (2, 3, 4)}
    return {"policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed, "cubes": run.arm,
            "run_id": run.run_dir.name, "causal": True, "final_success": last["success_rate"], **lastk,
            "success_rate": last["success_rate"], "final_step": last["step"],
            "final_dist_median": last["final_dist_median"], "final_dist_mad": last["final_dist_mad"],
            "queries": int(queried.sum()), **dataclasses.asdict(costs)}


def online_summary(finals: list[dict[str, Any]], design: Design = Design.GROUP) -> pa.Table:
    """The replay frontier's summary of online cells: per (policy, budget) the mean over seeds of every column,
    the Pareto front, and for success the **anytime-valid** interval of the anytime design (the seeds were added
    while looking; the other designs keep the summary's t interval, a description of the cell: their verdicts
    are judged on paired differences); the other columns keep t intervals, which the tables do not print."""
    summary = summarise(pa.Table.from_pylist(finals)).to_pylist()
    for s in summary:
        if design.seeds_added_while_looking:
            values = [f["success_rate"] for f in finals
                      if f["policy"] == s["policy"] and f["budget_pct"] == s["budget_pct"]]
            s["success_rate"], s["success_rate_ci_low"], s["success_rate_ci_high"] = anytime_interval(values)
        s["source"] = "online"
        s["design"] = design.value
    return pa.Table.from_pylist(summary)


def replay_screen(plan: OnlinePlan) -> dict[tuple[str, float], ReplayScreen]:
    """Each pair's replay verdict against random from the replay frontier ``plan.screen`` (paired by seed, bootstrap
    95 % CI over the replay's seeds); empty without a screen. Refuses a frontier of another log, or one that lacks
    a pair's cells."""
    if not plan.screen:
        return {}
    path = Path(plan.screen) / "frontier.parquet"
    if not path.exists():
        raise FrontierError(f"`screen` {plan.screen}: no frontier.parquet there (a replay frontier folder)")
    cells = pq.read_table(path).to_pylist()
    logs = {c["log_run_id"] for c in cells}
    if logs != {plan.log_run_id}:
        raise FrontierError(f"`screen` {plan.screen} is a frontier of {', '.join(sorted(logs))}, not of "
                            f"{plan.log_run_id}")
    by = {(c["policy"], c["budget_pct"], c["seed"]): c["success_rate"] for c in cells}
    out = {}
    for policy, own, budget in plan.pairs():
        seeds = sorted(s for (p, b, s) in by if p == policy and b == own and (BASELINE, budget, s) in by)
        if not seeds:
            raise FrontierError(f"`screen` {plan.screen} has no cells of {policy} @ {own:g} % paired with "
                                f"{BASELINE} @ {budget:g} %")
        verdict = judge(*mean_ci([by[(policy, own, s)] - by[(BASELINE, budget, s)] for s in seeds]))
        out[(policy, budget)] = ReplayScreen(verdict.mean, verdict.kind, len(seeds), verdict.kind.startswith("worse"))
    return out


def pair_interval(plan: OnlinePlan, diffs: list[float]) -> tuple[float, float, float]:
    """The design's interval of a pair's paired differences at a look: the group design's repeated interval,
    the fixed design's t interval, the anytime design's confidence sequence on [-1, 1]."""
    return plan.design.interval(diffs, plan.group_design() if plan.design.has_planned_looks else None)


def judge_pairs(plan: OnlinePlan, outcomes: dict[tuple[str, float, int], float],
                looks: dict[tuple[str, float], int] | None = None) -> list[PairVerdict]:
    """Each policy against random at each budget: the paired difference of the outcome over the seeds of the
    pair's look (``looks``: seeds per pair; default every seed both cells have), the design's 95 % interval
    (:func:`pair_interval`) and the verdict of ``stats.judge`` on it. An anytime pair that reached ``max_seeds``
    also gets ``exploratory_*``: what a fixed-n t interval would say of the same runs, labelled exploratory (a
    second reading chosen after looking is a forking path, not a result)."""
    out = []
    nan = float("nan")
    for policy, own_budget, budget in plan.pairs():
        seeds = sorted(s for (p, b, s) in outcomes if p == policy and b == own_budget
                       and (BASELINE, budget, s) in outcomes)
        if looks is not None:
            seeds = seeds[: looks[(policy, budget)]]
        diffs = [outcomes[(policy, own_budget, s)] - outcomes[(BASELINE, budget, s)] for s in seeds]
        verdict = judge(*pair_interval(plan, diffs)) if len(diffs) > 1 else Verdict("too few seeds", nan, nan, nan)
        extra = (judge(*t_interval(diffs)) if plan.design.seeds_added_while_looking and len(seeds) == plan.max_seeds
                 else None)
        flagged = collapses(diffs)
        out.append(PairVerdict(
            policy, budget, BASELINE, len(seeds), 2 * len(seeds), verdict.mean, verdict.low, verdict.high,
            float(np.std(diffs, ddof=1)) if len(diffs) > 1 else nan, verdict.kind, verdict.kind not in UNDECIDED,
            plan.design, plan.outcome, len(flagged), extra.low if extra else nan, extra.high if extra else nan,
            extra.kind if extra else ""))
    return out


def next_seeds(plan: OnlinePlan, seeds: dict[tuple[str, float], int],
               verdicts: list[PairVerdict]) -> dict[tuple[str, float], int]:
    """The seeds each cell has after the next round: the next look (anytime: ``round_seeds`` more, up to
    ``max_seeds``) for each policy whose verdict is undecided and not screened, and for random at that budget;
    the others keep theirs."""
    grown = dict(seeds)
    looks = plan.planned_looks()
    for v in verdicts:
        if not v.open:
            continue
        own = 0.0 if v.policy in BUDGET_FREE else v.budget_pct
        later = [n for n in looks if n > v.seeds]
        if not later:
            continue
        for cell in ((v.policy, own), (BASELINE, v.budget_pct)):
            grown[cell] = max(grown[cell], later[0])
    return grown


def pair_looks(plan: OnlinePlan, verdicts: list[PairVerdict] | None) -> dict[tuple[str, float], int]:
    """Seeds of each pair's next reading: the first look, then the next look of each undecided pair."""
    looks = plan.planned_looks()
    first = {(p, b): looks[0] for p, _, b in plan.pairs()}
    if verdicts is None:
        return first
    out = {}
    for v in verdicts:
        later = [n for n in looks if n > v.seeds]
        out[v.pair] = later[0] if v.open and later else v.seeds
    return out


def run_online_frontier(plan: OnlinePlan, log: ReplayLog, folder: Path, pool: TaskPool, force: bool = False,
                        on_progress: Callable[[str, int, int], None] | None = None) -> OnlineFrontier:
    """Run rounds of online runs until every verdict is decided or every undecided pair has ``max_seeds``; each
    run resumes, so an interrupted frontier continues where it stopped. Writes ``runs`` and ``verdicts``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock.acquire(lock.folder_lock(folder), f"online frontier folder {folder}")
    settings = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(plan).items()}
    claim(folder, RECORD, settings, ("log_run_id", "cubes", "sparq_tuning"), force, "an online frontier")
    screen = replay_screen(plan)
    seeds = {cell: plan.planned_looks()[0] for cell in plan.cells()}
    looks = pair_looks(plan, None)
    records = FolderRecords(folder)
    rounds = 0
    while True:
        rounds += 1
        runs = [_run_of(plan, log, folder, p, b, s) for (p, b), n in seeds.items() for s in plan.seeds(n)]
        label = f"online {plan.design.round_word} {rounds}"
        run_online(runs, pool, lambda done, total, _r, label=label: on_progress(label, done, total)
                   if on_progress else None)
        finals = [_final(r) for r in runs]
        key = plan.outcome.column
        outcomes = {(f["policy"], f["budget_pct"], f["seed"]): f[key] for f in finals}
        verdicts = [dataclasses.replace(v, screen=screen.get(v.pair), rounds=rounds)
                    for v in judge_pairs(plan, outcomes, looks)]
        _write(records, folder, finals, verdicts, plan.design)
        grown = next_seeds(plan, seeds, verdicts)
        if grown == seeds:
            break
        seeds, looks = grown, pair_looks(plan, verdicts)
    return OnlineFrontier(folder, finals, verdicts, rounds, plan.design)


def _write(records: FolderRecords, folder: Path, finals: list[dict[str, Any]], verdicts: list[PairVerdict],
           design: Design) -> None:
    records.write(folder / "runs.parquet", pa.Table.from_pylist(finals))
    records.write(folder / "summary.parquet", online_summary(finals, design))
    records.write(folder / "verdicts.parquet", pa.Table.from_pylist([v.to_row() for v in verdicts]))
