"""The prior halving played online (``tune --pruner prior``): one candidate's runs at a time, to the rung
``tune.prior_halving`` names, the value at that rung recorded, until the schedule is over.

Resumable without a record of its own: what a candidate reached is read from its runs (a rung is reached when
every one of its runs is past the rung's step), and the next job is a function of those values alone, so a killed
study run again chooses the job it was playing and continues it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.log.reader import open_run
from sparq_replay.online.runs import finished, run_online
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.tune.confirm import Arm, arm_value, references, rung_steps, runs_of
from sparq_replay.tune.optuna_study import Study
from sparq_replay.tune.plan import TunePlan
from sparq_replay.tune.prior_halving import Job, PriorHalving


@dataclass(frozen=True)
class OnlineStudy:
    """A study's online side: its plan and log, its folder, the Optuna study, where runs go and who is told."""

    plan: TunePlan
    log: ReplayLog
    folder: Path
    study: Study
    pool: TaskPool
    on_progress: Any = None


def _tell(study: Study, trial: Any, job: Job, stop: int | None, value: float) -> None:
    """Optuna told what a job reached, once: an intermediate value at a rung, the trial's value at the end."""
    now = study.trial(trial.number)
    if stop is not None:
        if job.rung + 1 not in now.intermediate_values:
            study.report(trial.number, job.rung + 1, value)
    elif Study.is_running(now):
        study.tell(trial.number, value)


def _from_disk(plan: TunePlan, log: ReplayLog, folder: Path, arms: dict[int, Arm], state: PriorHalving,
               stops: list[int | None], study: Study, trials: dict[int, Any]) -> None:
    """Every rung each candidate's runs have all passed (played before a kill, or linked by ``--reuse``),
    recorded in ``state`` and told to the study."""
    for n, arm in sorted(arms.items()):
        runs = runs_of(plan, log, folder, arm)
        for j, stop in enumerate(stops):
            if not all(finished(r, stop) for r in runs):
                break
            value = arm_value(runs, plan.outcome, stop)[0]
            state.record(Job(n, j), value)
            _tell(study, trials[n], Job(n, j), stop, value)


def confirm_prior(online: OnlineStudy, trials: dict[int, Any], arms: dict[int, Arm],
                  prior: dict[int, float]) -> dict[int, int]:
    """Play the schedule, then the references to the end; each candidate left short of the end is pruned at the
    last rung it reached. Returns the rung each pruned candidate stopped at, as ``study._side_by_side`` does."""
    plan, log, folder, study, pool, on_progress = (online.plan, online.log, online.folder, online.study, online.pool,
                                                   online.on_progress)
    stops = rung_steps(plan, log.steps)
    state = PriorHalving(prior, len(stops), plan.reduction)
    _from_disk(plan, log, folder, arms, state, stops, study, trials)
    while (job := state.next_job()) is not None:
        runs = runs_of(plan, log, folder, arms[job.candidate])
        stop = stops[job.rung]
        label = f"c{job.candidate} to rung {job.rung + 1}/{len(stops)}"
        run_online(runs, pool, (lambda d, n, _r, label=label: on_progress(label, d, n)) if on_progress else None,
                   stop_at=stop)
        value = arm_value(runs, plan.outcome, stop)[0]
        state.record(job, value)
        _tell(study, trials[job.candidate], job, stop, value)
    ref_runs = [r for a in references(plan) for r in runs_of(plan, log, folder, a)]
    run_online(ref_runs, pool, (lambda d, n, _r: on_progress("references", d, n)) if on_progress else None)
    pruned_at: dict[int, int] = {}
    for n in sorted(arms):
        if state.reached(n) == len(stops):
            continue
        pruned_at[n] = state.reached(n)
        if Study.is_running(study.trial(trials[n].number)):
            study.set_attr(trials[n].number, "steps_at_prune", sum(open_run(r.run_dir).manifest.steps_done
                                                                   for r in runs_of(plan, log, folder, arms[n])))
            study.prune(trials[n].number)
    return pruned_at
