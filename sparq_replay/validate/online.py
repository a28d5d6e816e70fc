"""The online ground-truth runs of a validation: ``collect`` runs, ``jobs`` at a time, each resumable."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

import pyarrow as pa

from sparq_replay.collect import collect_run
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.validate.plan import OnlineRun


def finished(run: OnlineRun) -> bool:
    """Whether the run's folder holds a complete run."""
    try:
        return Manifest.load(run.run_dir).status == "complete"
    except ValueError:
        return False


def _collect(run: OnlineRun) -> Manifest:
    return collect_run(run.folder, run.config, run.policy, run.seed, resume=True)


def run_online(runs: Sequence[OnlineRun], jobs: int,
               on_progress: Callable[[int, int, OnlineRun | None], None] | None = None) -> None:
    """Collect every unfinished run (an interrupted one is continued from its checkpoint)."""
    todo = [r for r in runs if not finished(r)]
    done = len(runs) - len(todo)
    if on_progress:
        on_progress(done, len(runs), None)

    def report(run: OnlineRun) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(done, len(runs), run)

    if jobs <= 1 or len(todo) <= 1:
        for run in todo:
            _collect(run)
            report(run)
        return
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        pending = {pool.submit(_collect, run): run for run in todo}
        while pending:
            ready, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in ready:
                run = pending.pop(future)
                future.result()
                report(run)


def online_evals(runs: Sequence[OnlineRun]) -> list[dict[str, Any]]:
    """Every evaluation of every finished run, keyed by (cubes, policy, budget, seed)."""
    rows = []
    for run in runs:
        evals: pa.Table = open_run(run.run_dir, require_complete=True).read("evals")
        for e in evals.to_pylist():
            rows.append({"cubes": run.cubes, "policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed,
                         "step": e["step"], "success_rate": e["success_rate"], "mean_return": e["mean_return"]})
    return rows
