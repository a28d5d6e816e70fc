"""A campaign: every (policy, seed) run of a config, in this process or on a task pool (local processes, Ray).

Progress is one rich bar per run (steps/s, success so far, queries used). On a pool each run is a task with
one torch thread per core (faster here than two threads in one process); the tasks report progress through
the pool's queue.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from sparq_replay.bars import RateColumn
from sparq_replay.collect import RunProgress, collect_run, prepare_run_dir, run_id_for
from sparq_replay.config import CampaignConfig, load_campaign
from sparq_replay.log.manifest import Manifest
from sparq_replay.pool import LocalPool, TaskPool, drain
from sparq_replay.querying.registry import require_online
from sparq_replay.querying.tuning import query_config_for


def campaign_from(config: Path | None, policies: tuple[str, ...] | None = None, steps: int | None = None,
                  seeds: tuple[int, ...] | None = None, budget: float | None = None, sparq_tuning: str = "rate",
                  cube_seed: int | None = None) -> CampaignConfig:
    """The campaign of a TOML file (or the defaults) with single fields overridden, validated, and every policy
    resolved and able to run online. A ``budget`` sets the policy at that budget exactly as a replay cell at it
    (:func:`~sparq_replay.querying.tuning.query_config_for`: random's p = b / 100, SPARQ's C by ``sparq_tuning``);
    without one, the campaign's own query table applies."""
    campaign = load_campaign(config) if config else CampaignConfig()
    changes: dict[str, Any] = {}
    if policies is not None:
        changes["policies"] = policies
    if steps is not None:
        changes["steps"] = steps
    if seeds is not None:
        changes["seeds"] = seeds
    if budget is not None:
        changes["query"] = query_config_for(campaign.query, budget, sparq_tuning)
    if cube_seed is not None:
        changes["cube_seed"] = cube_seed
    campaign = dataclasses.replace(campaign, **changes).validate()
    for name in campaign.policies:
        require_online(name)
    return campaign


def _bar(console: Console) -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        RateColumn(), TextColumn("success {task.fields[success]:.2f}"),
        TextColumn("queries {task.fields[queries]}"), TimeElapsedColumn(), console=console, transient=False,
    )


def _update(bar: Progress, tasks: dict[str, Any], p: RunProgress) -> None:
    bar.update(tasks[p.run_id], completed=p.steps_done, success=p.successes / max(p.episodes, 1), queries=p.queries)


def branch_worker_fits(pool: TaskPool) -> bool:
    """Whether each run can have a second core for its branch worker: locally, when the runs at once take at
    most half the cores; on Ray, when each task reserves two cores or more."""
    return pool.cpus_per_task >= 2 if pool.remote else 2 * pool.slots <= (os.cpu_count() or 1)


def _worker(out: Path, config: CampaignConfig, policy: str, seed: int, resume: bool, force: bool,
            q: Any, threads: int, branch_worker: bool) -> Manifest:
    every = max(1, config.steps // 200)

    def report(p: RunProgress) -> None:
        if p.steps_done % every == 0 or p.steps_done == p.steps_target:
            q.put(p)

    return collect_run(out, config, policy, seed, resume=resume, force=force, on_progress=report, threads=threads,
                       branch_worker=branch_worker)


def run_campaign(config: CampaignConfig, out: Path, resume: bool = False, force: bool = False, jobs: int = 1,
                 console: Console | None = None, pool: TaskPool | None = None,
                 branch_worker: bool | None = None) -> list[Manifest]:
    """Collect every (policy, seed) run, ``jobs`` at a time here or on ``pool``; existing folders are checked
    before anything starts, and on a pool of other machines ``out`` must be a folder every node sees.
    ``branch_worker``: simulate each dense run's counterfactual branch in a second process (None: when
    :func:`branch_worker_fits`)."""
    console = console or Console(stderr=True)
    pool = pool or LocalPool(jobs)
    worker = branch_worker_fits(pool) if branch_worker is None else branch_worker
    pairs = [(p, s) for p in config.policies for s in config.seeds]
    if not force:
        for p, s in pairs:  # fail on the first unusable folder before spending any compute
            prepare_run_dir(out, run_id_for(config.name, p, s), resume, force=False)
    if pool.remote:
        pool.require_shared(out)
    out = Path(out).resolve()  # a task's working folder may differ from ours
    results: dict[int, Manifest] = {}
    with _bar(console) as bar:
        tasks = {run_id_for(config.name, p, s): bar.add_task(run_id_for(config.name, p, s), total=config.steps,
                                                              success=0.0, queries=0)
                 for p, s in pairs}
        if pool.slots == 1 and not pool.remote:
            return [collect_run(out, config, p, s, resume=resume, force=force, branch_worker=worker,
                                on_progress=lambda pr: _update(bar, tasks, pr)) for p, s in pairs]
        with pool.progress_queue() as q:
            update = lambda pr: _update(bar, tasks, pr)  # noqa: E731
            pool.map(_worker, [(out, config, p, s, resume, force, q, pool.cpus_per_task, worker) for p, s in pairs],
                     lambda i, manifest: results.__setitem__(i, manifest), on_idle=lambda: drain(q, update))
            drain(q, update)
    return [results[i] for i in range(len(pairs))]
