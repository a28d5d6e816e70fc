"""Online runs as ground truth: ``collect`` runs on a task pool, each resumable.

Below every command that measures against online runs (``validate``'s like-with-like runs, the explainer's
online arms): each names its runs by an ``arm`` of its own (which cubes, which observation) beside the policy,
budget and seed.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from sparq_replay import numerics
from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import CampaignConfig
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.numerics import NumericsWarning, numerics_differences
from sparq_replay.online.collect import CollectOptions, collect_run, run_id_for, same_config
from sparq_replay.querying.tuning import query_config_for, with_settings
from sparq_replay.rows import Row


def online_config(base: CampaignConfig, steps: int, cube_seed: int, budget_pct: float, policy: str, seed: int,
                  sparq_tuning: str = "rate", settings: tuple[tuple[str, Any], ...] = ()) -> CampaignConfig:
    """The campaign of one online run that a replay cell stands for: a log's config ``base`` with its ``steps``,
    the policy at the budget by the replay's own rule (``query_config_for``) and the cell's own query
    ``settings`` over it (``CellSpec.query``), the cube sequence ``cube_seed`` (-1: the run's own seed's), and a
    sparse log (ground truth, never replayed)."""
    query = with_settings(query_config_for(base.query, budget_pct, sparq_tuning), settings)
    return dataclasses.replace(
        base, steps=steps, policies=(policy,), seeds=(seed,), query=query, cube_seed=cube_seed,
        log=dataclasses.replace(base.log, dense=False)).validate()


@dataclass(frozen=True)
class OnlineRun:
    """One online run: which arm of a comparison, the policy at a budget, the learner seed, where, and how."""

    arm: str
    """The comparison's own label: ``validate``'s cubes ('log', 'fresh'), scenario (e)'s observation."""
    policy: str
    budget_pct: float
    seed: int
    folder: Path
    """The folder its run folder goes in (``collect --out``)."""
    config: CampaignConfig

    @property
    def run_dir(self) -> Path:
        return self.folder / run_id_for(self.config.name, self.policy, self.seed)


def finished(run: OnlineRun, stop_at: int | None = None) -> bool:
    """Whether the run's folder holds a complete run of the run's own settings and of this process's numerics
    (with ``stop_at``: or one paused at or past that step). A run of other settings or numerics (a reused or linked
    folder, a run made on another machine or before numerics were pinned) is not taken for it: collecting it is
    then refused by ``collect_run``, naming what differs."""
    try:
        m = Manifest.load(run.run_dir)
    except ValueError:
        return False
    done = m.status == "complete" or (stop_at is not None and m.status == "paused" and m.steps_done >= stop_at)
    return (done and m.policy == run.policy and same_config(m.config, run.config)
            and not numerics_differences(m.platform, numerics.here()))


def _collect(run: OnlineRun, threads: int, stop_at: int | None = None) -> Manifest:
    options = CollectOptions(resume=True, threads=threads, stop_at=stop_at)
    return collect_run(run.folder, run.config, run.policy, run.seed, options)


def run_online(runs: Sequence[OnlineRun], pool: TaskPool,
               on_progress: Callable[[int, int, OnlineRun | None], None] | None = None,
               stop_at: int | None = None) -> None:
    """Collect every unfinished run (an interrupted one is continued from its checkpoint); with ``stop_at`` each
    only to its first checkpoint at or past that step (``collect_run``'s pause). On a pool of other machines the
    runs' folders must be ones every node sees."""
    todo = [r for r in runs if not finished(r, stop_at)]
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

    pool.map(_collect, [(run, pool.cpus_per_task, stop_at) for run in todo], report)


def online_evals(runs: Sequence[OnlineRun]) -> list[Row]:
    """Every evaluation of every finished run, keyed by (arm, policy, budget, seed)."""
    rows = []
    for run in runs:
        evals: pa.Table = open_run(run.run_dir, require_complete=True).read("evals")
        for e in evals.to_pylist():
            rows.append({"arm": run.arm, "policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed,
                         "step": e["step"], "success_rate": e["success_rate"], "mean_return": e["mean_return"]})
    return rows


def reusable_home(run: OnlineRun, root: Path, sources: Sequence[Path]) -> OnlineRun | None:
    """The same run (its path under ``root``) finished, with its settings, in one of ``sources`` (folders of the
    same layout), or None: a run of another log, budget rule or settings at that path is not it."""
    rel = run.folder.resolve().relative_to(Path(root).resolve())
    for source in sources:
        home = dataclasses.replace(run, folder=Path(source).resolve() / rel)
        if finished(home):
            return home
    return None


def link_finished_runs(runs: Sequence[OnlineRun], root: Path, sources: Sequence[Path]) -> int:
    """Hard-link into place each of ``runs`` (under ``root``) that is not there and that a folder of ``sources``
    holds complete with the same settings (``tune --reuse``); never over a run there, and a run of other settings
    at the same path (another log's, whose folder names are the same) is left where it is. Returns the runs linked."""
    linked, other_numerics = 0, []
    for run in runs:
        if run.run_dir.exists():
            continue
        home = reusable_home(run, root, sources)
        if home is not None:
            _link_run(home.run_dir, run.run_dir)
            linked += 1
        else:
            other_numerics += _numerics_apart(run, root, sources)
    if other_numerics:
        warnings.warn(f"{len(other_numerics)} run(s) in the reused folders were not reused: made with other numerics "
                      f"({other_numerics[0]}); they are run here again", NumericsWarning, stacklevel=2)
    return linked


def _numerics_apart(run: OnlineRun, root: Path, sources: Sequence[Path]) -> list[str]:
    """How the numerics of ``run``'s complete twin in ``sources`` (same settings) differ from this process's, if
    there is such a twin: one item, else none."""
    rel = run.folder.resolve().relative_to(Path(root).resolve())
    for source in sources:
        try:
            m = Manifest.load(Path(source).resolve() / rel / run.run_dir.name)
        except ValueError:
            continue
        if m.status == "complete" and m.policy == run.policy and same_config(m.config, run.config):
            differ = numerics_differences(m.platform, numerics.here())
            if differ:
                return ["; ".join(differ)]
    return []


def _link_run(source: Path, target: Path) -> None:
    """A run folder hard-linked file by file into ``target`` (which must not exist): shared, not copied."""
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(source, target, copy_function=os.link)


def link_complete_runs(source: Path, folder: Path) -> int:
    """Hard-link every complete run under ``source/online`` into ``folder/online`` (never over a run there), its
    settings unread: for two folders of one log and one command (the explainer's interventions and its online
    counterparts), which then share the runs they have in common. Across folders of other logs or commands, whose
    runs can sit at the same paths with other settings, :func:`link_finished_runs` links only the runs wanted."""
    linked = 0
    for manifest in sorted((Path(source) / "online").glob("*/*/*/manifest.json")):
        run = manifest.parent
        if Manifest.load(run).status != "complete":
            continue
        target = Path(folder) / "online" / run.relative_to(Path(source) / "online")
        if target.exists():
            continue
        _link_run(run, target)
        linked += 1
    return linked
