"""``collect`` (online SAC training with the oracle at every step, logged to Parquet) and ``runs`` (list them)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import (
    RUNS,
    OldOutRunsOption,
    RayCpusOption,
    RayOption,
    RunsOption,
    SeedsOption,
    TuningOption,
    err_console,
    fail,
    guarded,
    interruptible,
    parse_list,
    parse_seeds,
    print_tables,
    renamed,
    run_bars,
    task_pool,
)
from sparq_replay.querying.tuning import SparqTuning

ConfigOption = Annotated[Path | None, typer.Option("--config", "-c", help="A campaign: a TOML file, or the name of a "
                                                  "shipped one (quick, paper, ...; sparq-replay campaigns).")]
CollectPolicyOption = Annotated[str | None, typer.Option("--policy", "-p", help="Query policies, comma-separated "
                                                         "(registry names or module:Class).")]
StepsOption = Annotated[int | None, typer.Option("--steps", "-n", help="Steps per run (overrides the config; named "
                                                 "in the run's id).")]
SeedOption = Annotated[int | None, typer.Option("--seed", help="One seed (shorthand for --seeds S).")]
BudgetOption = Annotated[float | None, typer.Option("--budget", "-b", help="Hard query budget, % of steps, in "
                                                    "[0, 100]; sets the policy at that budget as the frontier's cell "
                                                    "at it (random p = b/100, SPARQ's C by --sparq-tuning); named in "
                                                    "the run's id.")]
CubeSeedOption = Annotated[int | None, typer.Option("--cube-seed", help="Seed of the cube sequence for every run "
                                                    "(default: each run's own seed).")]
TaskOption = Annotated[str | None, typer.Option("--task", help="The task (default: the campaign's `task`, else "
                                               "'cube'): a name `sparq-replay tasks` lists, or module:Class.")]
ResumeOption = Annotated[bool, typer.Option("--resume", help="Continue interrupted runs from their last checkpoint.")]
ReplaceOption = Annotated[bool, typer.Option("--force", help="Replace existing run folders.")]
RunJobsOption = Annotated[int, typer.Option("--jobs", "-j", help="Runs in parallel (one process and torch thread "
                                            "each).")]
BranchWorkerOption = Annotated[bool | None, typer.Option("--branch-worker/--inline-branch", help="Simulate the "
                                                         "counterfactual branch in a second process per run (the "
                                                         "same log; default: when a core is free for it).")]


def _summaries(runs_root: Path, run_ids: list[str]) -> list[object]:
    from sparq_replay.report.summary import run_summary

    return [run_summary(runs_root / r) for r in run_ids]


def _run_progress(bar: Any, planned: list[tuple[Any, Any, str]], steps: int) -> Any:
    """The collect bars' callback: one bar per planned run, its steps, success so far and queries."""
    tasks = {run_id: bar.add_task(run_id, total=steps, success=0.0, queries=0) for _, _, run_id in planned}

    def progress(p: Any) -> None:
        bar.update(tasks[p.run_id], completed=p.steps_done, success=p.successes / max(p.episodes, 1),
                   queries=p.queries)

    return progress


@app.command()
def collect(config: ConfigOption = None, policy: CollectPolicyOption = None, steps: StepsOption = None,
            seed: SeedOption = None, seeds: SeedsOption = None, budget_pct: BudgetOption = None,
            sparq_tuning: TuningOption = SparqTuning.RATE, cube_seed: CubeSeedOption = None,
            runs_root: RunsOption = RUNS, resume: ResumeOption = False, force: ReplaceOption = False,
            jobs: RunJobsOption = 1, branch_worker: BranchWorkerOption = None, ray: RayOption = None,
            ray_cpus: RayCpusOption = 1, old_out: OldOutRunsOption = None, task: TaskOption = None) -> None:
    """Train SAC with a query policy, consulting the oracle at every step, and log both branches to Parquet."""
    from sparq_replay.online.campaign import campaign_from, planned_runs, run_campaign
    from sparq_replay.report.tables import runs_table

    runs_root = renamed(runs_root, old_out, "collect --out", "--runs", RUNS)
    if seed is not None and seeds is not None:
        fail("give --seed or --seeds, not both")
    if resume and force:
        fail("give --resume or --force, not both")
    if jobs < 1:
        fail(f"--jobs must be >= 1, got {jobs}")
    seed_list = (seed,) if seed is not None else parse_seeds(seeds) if seeds is not None else None
    policies = parse_list(policy, str, "--policy") if policy is not None else None
    campaign = guarded(lambda: campaign_from(config, policies, steps, seed_list, budget_pct, sparq_tuning, cube_seed,
                                             task))
    with (interruptible("unfinished runs are marked 'interrupted'; continue them with --resume"),
          task_pool(jobs, ray, ray_cpus) as pool, run_bars(err_console()) as bar):
        progress = _run_progress(bar, planned_runs(campaign), campaign.steps)
        manifests = guarded(lambda: run_campaign(campaign, runs_root, resume=resume, force=force, pool=pool,
                                                 branch_worker=branch_worker, on_progress=progress))
    print_tables(runs_table(_summaries(runs_root, [m.run_id for m in manifests]), "collected runs"), "table")


@app.command()
def tasks() -> None:
    """List the tasks a campaign can name: the built-in ones and those installed packages register."""
    from sparq_replay.report.tables import tasks_table
    from sparq_replay.sim.tasks import tasks as known_tasks

    print_tables(tasks_table(known_tasks()), "table")


@app.command()
def runs(runs_root: RunsOption = RUNS, old_out: OldOutRunsOption = None) -> None:
    """List the runs under --runs with status, steps and success."""
    from sparq_replay.log.reader import list_runs
    from sparq_replay.report.tables import runs_table

    runs_root = renamed(runs_root, old_out, "runs --out", "--runs", RUNS)
    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root} (give --runs or set SPARQ_RUNS)")
    found = list_runs(runs_root)
    if not found:
        fail(f"no runs in {runs_root}")
    print_tables(runs_table(_summaries(runs_root, [r.path.name for r in found]), f"runs in {runs_root}"), "table")


@app.command()
def campaigns() -> None:
    """List the shipped campaigns, one line each (use one with --config NAME)."""
    from sparq_replay.config import campaign_summaries

    for line in campaign_summaries():
        sys.stdout.write(line + "\n")
