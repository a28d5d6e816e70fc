"""A tuning study end to end: candidates from Optuna, the replay's screen, online confirmation, the tables.

Layout of a study's folder::

    tune.json             what was asked (a resumed study must ask the same; more candidates or another
                          --online-top may change)
    study.journal         Optuna's own storage (its journal file): the 'replay' study (a trial a candidate, its
                          value the replay score) and the 'online' study (a trial a confirmed candidate, its
                          intermediate values at the rungs, pruned or complete with its online score)
    cells/<cell>.*.parquet every finished replay cell (the one cell store, ``replay/cell_store.py``)
    online/<arm>/b<budget>/<run>/  the online runs (resumable ``collect`` runs; random and the paper's
                          settings under 'log', the online frontier's layout, so ``--reuse`` links its runs in)
    candidates.parquet    one row a candidate: its settings, replay score, online score, verdicts
    online-runs.parquet   one row an online run: arm, seed, steps done, outcome, pruned
    tune-summary.json     the measurement: rank correlation, regret, costs
    tune.html/.png/.svg   the report (written by the command)

Everything is written as it finishes; a killed study run again with the same command continues where it stopped
(a trial Optuna holds as running is scored again from the cells and runs on disk). One writer a folder.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sparq_replay import faults, numerics
from sparq_replay.cluster.pool import TaskPool
from sparq_replay.log import lock
from sparq_replay.log.reader import open_run
from sparq_replay.log.record import claim
from sparq_replay.numerics import numerics_label
from sparq_replay.online.runs import link_finished_runs, run_online
from sparq_replay.replay.cell_store import CellStore
from sparq_replay.replay.runner import PoolRunner
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.tune import optuna_study
from sparq_replay.tune.confirm import Arm, arm_value, halve, references, rung_steps, runs_of
from sparq_replay.tune.optuna_study import JOURNAL, Study  # noqa: F401 (JOURNAL re-exported)
from sparq_replay.tune.plan import COMPARED, RECORD, Pruner, TunePlan
from sparq_replay.tune.prior_online import OnlineStudy, confirm_prior
from sparq_replay.tune.screen import (
    ReplayScore,
    cell_store,
    cells_of,
    link_finished_cells,
    reference_cells,
    replay_score,
    run_cells,
)
from sparq_replay.tune.space import Param, settings_of

Progress = Callable[[str, int, int], None]
storage_of = optuna_study.storage


@dataclass
class Candidate:
    """A candidate as the study knows it."""

    number: int
    params: dict[str, Any]
    replay: ReplayScore | None
    """Its replay score; None when the study screens by nothing."""

    @property
    def settings(self) -> tuple[tuple[str, Any], ...]:
        return settings_of(self.params)

    @property
    def replay_mean(self) -> float:
        """Its replay score's mean (every candidate of a study that screens by the replay has one)."""
        assert self.replay is not None, f"candidate {self.number} has no replay score"
        return float(self.replay["replay"])


@dataclass(frozen=True)
class Reached:
    """What a study reached online: each confirmed candidate's arm, the rung each pruned one stopped at (1-based),
    the pruned ones run to the end anyway, the rungs' steps (None: the end), the steps each pruned candidate's runs
    had made when pruned; and, from the whole study, every candidate and those confirmed."""

    arms: dict[int, Arm]
    pruned_at: dict[int, int]
    checked: tuple[int, ...]
    rungs: tuple[int | None, ...]
    steps_at_prune: dict[int, int]
    candidates: tuple[Candidate, ...] = ()
    chosen: tuple[Candidate, ...] = ()


def _batch(plan: TunePlan) -> int:
    return 8 if plan.sampler == "tpe" else plan.candidates


def propose_and_screen(plan: TunePlan, study: Study, space: tuple[Param, ...], cache: CellStore,
                       runner: PoolRunner | None, on_progress: Progress | None) -> list[Candidate]:
    """Ask Optuna for the candidates (a batch at a time), score each by replay cells (``runner``; None: no screen,
    the candidates are only asked) and tell the study; a trial left running by a killed study is scored again."""
    dists = optuna_study.distributions(space)
    wanted = plan.candidates if runner else plan.confirmed  # without a screen only the confirmed are asked
    while True:
        running = study.running()
        left = wanted - len(study.trials())
        if runner is None:
            for _ in range(max(0, left)):
                number = study.ask(dists)
                study.set_attr(number, "candidate", len(study.trials()) - 1)
            break
        if not running and left <= 0:
            break
        batch = running or [study.ask(dists) for _ in range(min(_batch(plan), left))]
        params = {number: study.params(number) for number in batch}
        specs = reference_cells(plan) + [c for n in batch for c in cells_of(plan, plan.policy, settings_of(params[n]))]
        run_cells(cache, runner, specs, (lambda d, n: on_progress("replay cells", d, n)) if on_progress else None)
        for number in batch:
            study.tell(number, replay_score(cache, cells_of(plan, plan.policy, settings_of(params[number])),
                                            plan)["replay"])
        if on_progress:
            best = study.best()
            on_progress(f"best so far, replay: c{best.number} {best.value:.3f}", 1, 1)
    out = []
    for t in sorted(study.trials(), key=lambda t: t.number)[:wanted]:
        score = replay_score(cache, cells_of(plan, plan.policy, settings_of(t.params)), plan) if runner else None
        out.append(Candidate(t.number, dict(t.params), score))
    return out


def choose(plan: TunePlan, candidates: list[Candidate]) -> list[Candidate]:
    """The candidates confirmed online: the best replay scores (ties: the earlier candidate), or without a screen
    the first ones asked."""
    if not plan.screen.by_replay:
        return candidates[: plan.confirmed]
    ranked = sorted(candidates, key=lambda c: (-c.replay_mean, c.number))
    return ranked[: plan.confirmed]


def _online_trials(study: Study, chosen: list[Candidate]) -> dict[int, Any]:
    """The online study's trial (a frozen view) of each chosen candidate (user attribute 'candidate'), created
    where missing."""
    have = {t.user_attrs.get("candidate"): t for t in study.trials()}
    for c in chosen:
        if c.number not in have:
            study.ask_for(c.params, {"candidate": c.number})
    return {t.user_attrs["candidate"]: t for t in study.trials()
            if t.user_attrs.get("candidate") in {c.number for c in chosen}}


def confirm_online(plan: TunePlan, log: ReplayLog, folder: Path, study: Study, chosen: list[Candidate],
                   pool: TaskPool, on_progress: Progress | None) -> Reached:
    """Online runs of the chosen candidates and the references: side by side with the synchronous halving, or
    one at a time in the replay's order (``--pruner prior``); then the check of pruned candidates. Returns what
    each arm reached."""
    trials = _online_trials(study, chosen)
    arms = {c.number: Arm(c.number, plan.policy, c.settings) for c in chosen}
    if plan.pruner is Pruner.PRIOR:
        prior = {c.number: c.replay_mean for c in chosen}
        pruned_at = confirm_prior(OnlineStudy(plan, log, folder, study, pool, on_progress), trials, arms, prior)
    else:
        pruned_at = _side_by_side(plan, log, folder, study, trials, arms, pool, on_progress)
    checked = check_pruned(plan, log, folder, arms, pruned_at, pool, on_progress)
    at_prune = {t.user_attrs["candidate"]: t.user_attrs.get("steps_at_prune", 0) for t in study.pruned()}
    return Reached(arms, pruned_at, tuple(checked), tuple(rung_steps(plan, log.steps)), at_prune)


def _side_by_side(plan: TunePlan, log: ReplayLog, folder: Path, study: Study, trials: dict[int, Any],
                  arms: dict[int, Arm], pool: TaskPool, on_progress: Progress | None) -> dict[int, int]:
    """Every candidate still running and the references to each rung together; at each rung but the last the
    synchronous halving (``confirm.halve``) prunes. Returns the rung each pruned candidate stopped at."""
    alive = {n for n in arms if not Study.is_pruned(trials[n])}
    pruned_at: dict[int, int] = {n: int(max(t.intermediate_values, default=0)) for n, t in trials.items()
                                 if Study.is_pruned(t)}
    rungs = rung_steps(plan, log.steps)
    for j, stop in enumerate(rungs):
        going = [arms[n] for n in sorted(alive)] + references(plan)
        runs = [r for a in going for r in runs_of(plan, log, folder, a)]
        label = f"online rung {j + 1}/{len(rungs)}"
        run_online(runs, pool, (lambda d, n, _r, label=label: on_progress(label, d, n)) if on_progress else None,
                   stop_at=stop)
        values = {n: arm_value(runs_of(plan, log, folder, arms[n]), plan.outcome, stop)[0] for n in sorted(alive)}
        if on_progress and values:
            lead = max(sorted(values), key=lambda n: values[n])
            on_progress(f"best so far, online rung {j + 1}: c{lead} {values[lead]:.3f}", 1, 1)
        for n, v in values.items():
            if stop is not None and (j + 1) not in trials[n].intermediate_values:
                study.report(trials[n].number, j + 1, v)
        faults.point("tune-rung")  # reported, not yet judged: the runs paused at the rung, the halving not done
        if stop is None:
            for n, v in values.items():
                if Study.is_running(trials[n]):
                    study.tell(trials[n].number, v)
            break
        kept = halve(values, plan.reduction) if len(values) > 1 else set(values)
        for n in sorted(alive - kept):
            study.set_attr(trials[n].number, "steps_at_prune", sum(open_run(r.run_dir).manifest.steps_done
                                                                   for r in runs_of(plan, log, folder, arms[n])))
            study.prune(trials[n].number)
            pruned_at[n] = j + 1
        alive = kept
    return pruned_at


def check_pruned(plan: TunePlan, log: ReplayLog, folder: Path, arms: dict[int, Arm], pruned_at: dict[int, int],
                 pool: TaskPool, on_progress: Progress | None) -> list[int]:
    """Run ``check_pruned`` pruned candidates to the end (the latest pruned, then the best at their rung)."""
    if not pruned_at or plan.check_pruned == 0:
        return []
    value = {n: arm_value(runs_of(plan, log, folder, arms[n]), plan.outcome,
                          rung_steps(plan, log.steps)[pruned_at[n] - 1])[0] for n in pruned_at}
    order = sorted(pruned_at, key=lambda n: (-pruned_at[n], -value[n], n))[: plan.check_pruned]
    runs = [r for n in order for r in runs_of(plan, log, folder, arms[n])]
    run_online(runs, pool, (lambda d, n, _r: on_progress("pruned, to the end", d, n)) if on_progress else None)
    return order


def run_tune(plan: TunePlan, log: ReplayLog, space: tuple[Param, ...], folder: Path, pool: TaskPool,
             force: bool = False, reuse: tuple[Path, ...] = (), on_progress: Progress | None = None) -> Reached:
    """Run (or continue) the study in ``folder``; returns what ``tune.measure.write_tables`` reads."""
    optuna_study.quiet()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock.acquire(lock.folder_lock(folder), f"tuning study folder {folder}")
    # The study's numbers are this machine's numerics': a study made under others is not continued (its Optuna
    # journal, cells and runs would mix two).
    claim(folder, RECORD, {**plan.settings(), "numerics": numerics_label(numerics.here())}, (*COMPARED, "numerics"),
          force, "a tuning study")
    screened = plan.screen.by_replay
    for source in reuse if screened else ():  # an unscreened study reads no cell
        link_finished_cells(Path(source), folder, plan)
    storage = optuna_study.storage(folder)
    cache = cell_store(folder)
    proposer = Study(storage, "replay" if screened else "online", optuna_study.sampler(plan.sampler, plan.seed))
    runner = PoolRunner(pool) if screened else None
    candidates = propose_and_screen(plan, proposer, space, cache, runner, on_progress)
    online = proposer if not screened else Study(storage, "online")
    chosen = choose(plan, candidates)
    if reuse:  # the chosen's and the references' runs that a --reuse folder holds with the same settings
        wanted = [Arm(c.number, plan.policy, c.settings) for c in chosen] + references(plan)
        link_finished_runs([r for a in wanted for r in runs_of(plan, log, folder, a)], folder, reuse)
    reached = confirm_online(plan, log, folder, online, chosen, pool, on_progress)
    return dataclasses.replace(reached, candidates=tuple(candidates), chosen=tuple(chosen))
