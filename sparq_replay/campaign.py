"""A campaign: every (policy, seed) run of a config, in this process or in parallel worker processes.

Progress is one rich bar per run (steps/s, success so far, queries used). With ``jobs > 1`` each run is a
separate process with one torch thread (faster here than two threads in one process); the workers report
progress through a queue.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import queue
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeElapsedColumn
from rich.text import Text

from sparq_replay.collect import RunProgress, collect_run, prepare_run_dir, run_id_for
from sparq_replay.config import CampaignConfig, load_campaign
from sparq_replay.log.manifest import Manifest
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


class RateColumn(ProgressColumn):
    """Steps per second, from rich's own speed estimate."""

    def render(self, task: Task) -> Text:
        return Text(f"{task.speed or 0.0:6.1f} steps/s")


def _bar(console: Console) -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        RateColumn(), TextColumn("success {task.fields[success]:.2f}"),
        TextColumn("queries {task.fields[queries]}"), TimeElapsedColumn(), console=console, transient=False,
    )


def _update(bar: Progress, tasks: dict[str, Any], p: RunProgress) -> None:
    bar.update(tasks[p.run_id], completed=p.steps_done, success=p.successes / max(p.episodes, 1), queries=p.queries)


def _worker(out: Path, config: CampaignConfig, policy: str, seed: int, resume: bool, force: bool,
            q: Any) -> Manifest:
    every = max(1, config.steps // 200)

    def report(p: RunProgress) -> None:
        if p.steps_done % every == 0 or p.steps_done == p.steps_target:
            q.put(p)

    return collect_run(out, config, policy, seed, resume=resume, force=force, on_progress=report)


def run_campaign(config: CampaignConfig, out: Path, resume: bool = False, force: bool = False, jobs: int = 1,
                 console: Console | None = None) -> list[Manifest]:
    """Collect every (policy, seed) run; existing folders are checked before anything starts."""
    console = console or Console(stderr=True)
    pairs = [(p, s) for p in config.policies for s in config.seeds]
    if not force:
        for p, s in pairs:  # fail on the first unusable folder before spending any compute
            prepare_run_dir(out, run_id_for(config.name, p, s), resume, force=False)
    results: list[Manifest] = []
    with _bar(console) as bar:
        tasks = {run_id_for(config.name, p, s): bar.add_task(run_id_for(config.name, p, s), total=config.steps,
                                                              success=0.0, queries=0)
                 for p, s in pairs}
        if jobs == 1:
            for p, s in pairs:
                results.append(collect_run(out, config, p, s, resume=resume, force=force,
                                           on_progress=lambda pr: _update(bar, tasks, pr)))
            return results
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            q = manager.Queue()
            futures = [pool.submit(_worker, out, config, p, s, resume, force, q) for p, s in pairs]
            while not all(f.done() for f in futures):
                try:
                    _update(bar, tasks, q.get(timeout=0.5))
                except queue.Empty:
                    pass
            while not q.empty():
                _update(bar, tasks, q.get())
            results = [f.result() for f in futures]
    return results
