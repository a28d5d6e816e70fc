"""The online ground-truth runs of a validation: ``collect`` runs on a task pool, each resumable."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pyarrow as pa

from sparq_replay.collect import collect_run
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.pool import TaskPool
from sparq_replay.validate.plan import OnlineRun


def finished(run: OnlineRun) -> bool:
    """Whether the run's folder holds a complete run."""
    try:
        return Manifest.load(run.run_dir).status == "complete"
    except ValueError:
        return False


def _collect(run: OnlineRun, threads: int) -> Manifest:
    return collect_run(run.folder, run.config, run.policy, run.seed, resume=True, threads=threads)


def run_online(runs: Sequence[OnlineRun], pool: TaskPool,
               on_progress: Callable[[int, int, OnlineRun | None], None] | None = None) -> None:
    """Collect every unfinished run (an interrupted one is continued from its checkpoint). On a pool of other
    machines the runs' folders must be ones every node sees."""
    todo = [r for r in runs if not finished(r)]
    done = len(runs) - len(todo)
    if on_progress:
        on_progress(done, len(runs), None)
    if todo and pool.remote:
        for folder in sorted({str(r.folder) for r in todo}):
            pool.require_shared(folder)

    def report(i: int, _manifest: Manifest) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(done, len(runs), todo[i])

    pool.map(_collect, [(run, pool.cpus_per_task) for run in todo], report)


def online_evals(runs: Sequence[OnlineRun]) -> list[dict[str, Any]]:
    """Every evaluation of every finished run, keyed by (cubes, policy, budget, seed)."""
    rows = []
    for run in runs:
        evals: pa.Table = open_run(run.run_dir, require_complete=True).read("evals")
        for e in evals.to_pylist():
            rows.append({"cubes": run.cubes, "policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed,
                         "step": e["step"], "success_rate": e["success_rate"], "mean_return": e["mean_return"]})
    return rows
