"""A campaign: every (policy, seed) run of a config, in this process or on a task pool (local processes, Ray).

On a pool each run is a task with one torch thread per core (faster here than two threads in one process); the
tasks report their progress through the pool's queue, and the caller hears it through one callback.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sparq_replay.cluster.pool import LocalPool, TaskPool, drain
from sparq_replay.config import CampaignConfig, load_campaign, safe_name
from sparq_replay.errors import InputError
from sparq_replay.log.manifest import Manifest
from sparq_replay.online.collect import CollectOptions, RunProgress, collect_run, prepare_run_dir, run_id_for
from sparq_replay.querying.registry import require_online
from sparq_replay.querying.tuning import query_config_for
from sparq_replay.sim.tasks import resolve_task


def campaign_from(config: Path | None, policies: tuple[str, ...] | None = None, steps: int | None = None,
                  seeds: tuple[int, ...] | None = None, budget_pct: float | None = None, sparq_tuning: str = "rate",
                  cube_seed: int | None = None, task: str | None = None) -> CampaignConfig:
    """The campaign of a TOML file (or the defaults) with single fields overridden, validated, and every policy
    resolved and able to run online. A ``budget`` sets the policy at that budget exactly as a replay cell at it
    (:func:`~sparq_replay.querying.tuning.query_config_for`: random's p = b / 100, SPARQ's C by ``sparq_tuning``);
    without one, the campaign's own query table applies. Every override of a setting (steps, budget, cube
    sequence, task) is named in the campaign's name, and so in each run's id (e.g. ``quick-b5-random-s1``). The
    task is resolved here (``sim/tasks.py``): an unknown one is refused before anything runs."""
    campaign = load_campaign(config) if config else CampaignConfig()
    changes: dict[str, Any] = {}
    suffix = ""  # a run's id names every setting the command line changed, so two experiments never share one
    if policies is not None:
        changes["policies"] = policies
    if seeds is not None:
        changes["seeds"] = seeds
    if steps is not None and steps != campaign.steps:
        changes["steps"] = steps
        suffix += f"-n{steps}"
    if budget_pct is not None:
        changes["query"] = query_config_for(campaign.query, budget_pct, sparq_tuning)
        suffix += f"-b{budget_pct:g}" + ("" if sparq_tuning == "rate" else f"-t{sparq_tuning}")
    if cube_seed is not None:
        changes["cube_seed"] = cube_seed
        suffix += f"-cubes{cube_seed}"
    if task is not None and task != campaign.env.task:
        changes["env"] = dataclasses.replace(campaign.env, task=task)
        suffix += f"-task-{safe_name(task)}"
    if suffix:
        changes["name"] = campaign.name + suffix
    campaign = dataclasses.replace(campaign, **changes).validate()
    for name in campaign.policies:
        require_online(name)
    resolve_task(campaign.env.task)
    return campaign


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

    return collect_run(out, config, policy, seed, CollectOptions(resume=resume, force=force, on_progress=report,
                                                                 threads=threads, branch_worker=branch_worker))


def planned_runs(config: CampaignConfig) -> list[tuple[str, int, str]]:
    """Every run of the campaign as (policy, seed, run id), in the order they are collected."""
    return [(p, s, run_id_for(config.name, p, s)) for p in config.policies for s in config.seeds]


def run_campaign(config: CampaignConfig, out: Path, resume: bool = False, force: bool = False, jobs: int = 1,
                 pool: TaskPool | None = None, branch_worker: bool | None = None,
                 on_progress: Callable[[RunProgress], None] | None = None) -> list[Manifest]:
    """Collect every (policy, seed) run, ``jobs`` at a time here or on ``pool``; existing folders are checked
    before anything starts, and on a pool of other machines ``out`` must be a folder every node sees.
    ``branch_worker``: simulate each dense run's counterfactual branch in a second process (None: when
    :func:`branch_worker_fits`). ``on_progress`` hears every run's progress, in this process."""
    if Path(out).exists() and not Path(out).is_dir():
        raise InputError(f"the `runs` folder {out} is not a folder")
    pool = pool or LocalPool(jobs)
    worker = branch_worker_fits(pool) if branch_worker is None else branch_worker
    runs = planned_runs(config)
    if not force:
        for _, _, run_id in runs:  # fail on the first unusable folder before spending any compute
            prepare_run_dir(out, run_id, resume, force=False)
    if pool.remote:
        pool.require_shared(out)
    out = Path(out).resolve()  # a task's working folder may differ from ours
    report = on_progress or (lambda _p: None)
    if pool.slots == 1 and not pool.remote:
        options = CollectOptions(resume=resume, force=force, branch_worker=worker, on_progress=report)
        return [collect_run(out, config, p, s, options)
                for p, s, _ in runs]
    results: dict[int, Manifest] = {}
    with pool.progress_queue() as q:
        pool.map(_worker, [(out, config, p, s, resume, force, q, pool.cpus_per_task, worker) for p, s, _ in runs],
                 lambda i, manifest: results.__setitem__(i, manifest), on_idle=lambda: drain(q, report))
        drain(q, report)
    return [results[i] for i in range(len(runs))]
