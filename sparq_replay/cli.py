"""The ``sparq-replay`` command line: typer commands that parse, build library objects, call them, format.

No logic lives here. Every expected failure (bad option, bad config, bad log) is a one-line ``error: ...`` on
stderr with exit code 2, never a traceback. The words every command shares are in ``cli_support.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli_label import label, relabel, teacher
from sparq_replay.cli_support import (
    ForceOption,
    FormatOption,
    FrontierOption,
    JobsOption,
    LearnerKind,
    LogOption,
    OldFromFrontierOption,
    OldOutRunsOption,
    OutputFormat,
    RayCpusOption,
    RayOption,
    ReplayMode,
    ResultsOption,
    RunsOption,
    SeedsOption,
    SparqTuning,
    SqlFormat,
    TuningOption,
    cell_progress,
    err_console,
    fail,
    flush_notices,
    guarded,
    interruptible,
    labelled,
    out_console,
    parse_list,
    parse_seeds,
    print_tables,
    progress_bar,
    renamed,
    run_bars,
    seeds_or_count,
    task_pool,
)
from sparq_replay.replay.frontier import DEFAULT_POLICIES

app = typer.Typer(help="Dense HiL-RL logs for SPARQ cube picking, replayable under any query policy and budget.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)

RUNS, RESULTS = Path("runs"), Path("results")
ALL_POLICIES = ",".join(DEFAULT_POLICIES)
PolicyOption = Annotated[str, typer.Option("--policy", "-p", help="Policies, comma-separated (registry names or "
                                           "module:Class).")]
BudgetsOption = Annotated[str, typer.Option("--budgets", help="Budgets in % of the log's steps, comma-separated, "
                                            "each in (0, 100].")]
NSeedsOption = Annotated[int | None, typer.Option("--n-seeds", help="N seeds counted from the log's own seed.")]
OutOption = Annotated[Path | None, typer.Option("--out", help="The folder this command writes (default: under "
                                                "--results, named after the log).")]
EvalEpisodesOption = Annotated[int, typer.Option("--eval-episodes", help="Held-out cubes per evaluation.")]
CampaignOption = Annotated[str | None, typer.Option("--campaign", help="The campaign whose runs to use, when the runs "
                                                    "folder holds several.")]


def _summaries(runs_root: Path, run_ids: list[str]) -> list[object]:
    from sparq_replay.summary import run_summary

    return [run_summary(runs_root / r) for r in run_ids]


@app.command()
def collect(
    config: Annotated[Path | None, typer.Option("--config", "-c", help="Campaign TOML (e.g. campaigns/quick.toml).")] = None,
    policy: Annotated[str | None, typer.Option("--policy", "-p", help="Query policies, comma-separated (registry "
                                               "names or module:Class).")] = None,
    steps: Annotated[int | None, typer.Option("--steps", "-n", help="Steps per run (overrides the config; named "
                                              "in the run's id).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="One seed (shorthand for --seeds S).")] = None,
    seeds: SeedsOption = None,
    budget: Annotated[float | None, typer.Option("--budget", "-b", help="Hard query budget, % of steps, in [0, 100]; "
                                                 "sets the policy at that budget as the frontier's cell at it "
                                                 "(random p = b/100, SPARQ's C by --sparq-tuning); named in the "
                                                 "run's id.")] = None,
    sparq_tuning: TuningOption = SparqTuning.rate,
    cube_seed: Annotated[int | None, typer.Option("--cube-seed", help="Seed of the cube sequence for every run "
                                                  "(default: each run's own seed).")] = None,
    runs_root: RunsOption = RUNS,
    resume: Annotated[bool, typer.Option("--resume", help="Continue interrupted runs from their last checkpoint.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace existing run folders.")] = False,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Runs in parallel (one process and torch thread each).")] = 1,
    branch_worker: Annotated[bool | None, typer.Option("--branch-worker/--inline-branch", help="Simulate the "
                                                       "counterfactual branch in a second process per run (the same "
                                                       "log; default: when a core is free for it).")] = None,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    old_out: OldOutRunsOption = None,
) -> None:
    """Train SAC with a query policy, consulting the oracle at every step, and log both branches to Parquet."""
    from sparq_replay.campaign import campaign_from, planned_runs, run_campaign
    from sparq_replay.tables import runs_table

    runs_root = renamed(runs_root, old_out, "collect --out", "--runs", RUNS)
    if seed is not None and seeds is not None:
        fail("give --seed or --seeds, not both")
    if resume and force:
        fail("give --resume or --force, not both")
    if jobs < 1:
        fail(f"--jobs must be >= 1, got {jobs}")
    seed_list = (seed,) if seed is not None else parse_seeds(seeds) if seeds is not None else None
    policies = parse_list(policy, str, "--policy") if policy is not None else None
    campaign = guarded(lambda: campaign_from(config, policies, steps, seed_list, budget, sparq_tuning, cube_seed))
    with (interruptible("unfinished runs are marked 'interrupted'; continue them with --resume"),
          task_pool(jobs, ray, ray_cpus) as pool, run_bars(err_console()) as bar):
        tasks = {run_id: bar.add_task(run_id, total=campaign.steps, success=0.0, queries=0)
                 for _, _, run_id in planned_runs(campaign)}

        def progress(p: object) -> None:
            bar.update(tasks[p.run_id], completed=p.steps_done, success=p.successes / max(p.episodes, 1),  # type: ignore[attr-defined]
                       queries=p.queries)  # type: ignore[attr-defined]

        manifests = guarded(lambda: run_campaign(campaign, runs_root, resume=resume, force=force, pool=pool,
                                                 branch_worker=branch_worker, on_progress=progress))
    print_tables(runs_table(_summaries(runs_root, [m.run_id for m in manifests]), "collected runs"), "table")


@app.command()
def runs(runs_root: RunsOption = RUNS, old_out: OldOutRunsOption = None) -> None:
    """List the runs under --runs with status, steps and success."""
    from sparq_replay.log.reader import list_runs
    from sparq_replay.tables import runs_table

    runs_root = renamed(runs_root, old_out, "runs --out", "--runs", RUNS)
    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root} (give --runs or set SPARQ_RUNS)")
    found = list_runs(runs_root)
    if not found:
        fail(f"no runs in {runs_root}")
    print_tables(runs_table(_summaries(runs_root, [r.path.name for r in found]), f"runs in {runs_root}"), "table")


@app.command()
def frontier(
    budgets: BudgetsOption = "5,10,20",
    log: LogOption = None,
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    policy: PolicyOption = ALL_POLICIES,
    seeds: SeedsOption = None,
    n_seeds: NSeedsOption = None,
    out: OutOption = None,
    jobs: JobsOption = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    curve_points: Annotated[int, typer.Option("--curve-points", help="Evaluations per cell (the last is final).")] = 4,
    eval_episodes: EvalEpisodesOption = 50,
    sparq_tuning: TuningOption = SparqTuning.rate,
    force: ForceOption = False,
    learner: Annotated[LearnerKind, typer.Option("--learner", help="'batched': every cell's SAC trained at once in "
                                                 "stacked tensors, bit-equal to SB3's; 'sb3': one stable-baselines3 "
                                                 "SAC per cell (the reference).")] = LearnerKind.batched,
    replay: Annotated[ReplayMode, typer.Option("--replay", help="What an unqueried step executes: 'logged' (the log's "
                                               "learner branch, fast) or 'own' (each cell's own proposal, simulated "
                                               "again from the logged state, about 10 ms of physics per cell-step; "
                                               "docs/fidelity.md).")] = ReplayMode.logged,
    fmt: FormatOption = OutputFormat.table,
    validation: Annotated[Path | None, typer.Option("--validation", help="A validate folder of this log whose "
                                                    "measured replay bias the outputs carry (default: its default "
                                                    "folder under --results, if it exists).")] = None,
    online: Annotated[bool, typer.Option("--online", help="Every cell an online run of the log's config instead of "
                                         "a replay, seeds added in rounds until each policy's verdict against "
                                         "random is decided (anytime-valid intervals).")] = False,
    first_seeds: Annotated[int, typer.Option("--first-seeds", help="With --online: seeds every cell starts with.")] = 3,
    round_seeds: Annotated[int, typer.Option("--round-seeds", help="With --online: seeds an undecided pair gets "
                                             "per round.")] = 2,
    max_seeds: Annotated[int, typer.Option("--max-seeds", help="With --online: the most seeds a cell gets.")] = 20,
    cubes: Annotated[str, typer.Option("--cubes", help="With --online: the log's cubes ('log') or fresh ones.")] = "log",
    screen: Annotated[Path | None, typer.Option("--screen", help="With --online: a replay frontier folder of the same "
                                                "log; pairs it calls worse than random keep their first seeds.")] = None,
    design: Annotated[str, typer.Option("--design", help="With --online: 'sequential' (seeds in rounds, anytime-valid "
                                        "intervals) or 'fixed' (--max-seeds a cell, one round, fixed-n "
                                        "intervals).")] = "sequential",
) -> None:
    """Replay a log under every policy and budget, retrain SAC per cell, and map the success-vs-budget front."""
    from sparq_replay.charts import frontier_chart, save_chart
    from sparq_replay.replay.frontier import plan_frontier, run_frontier
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.tables import frontier_tables
    from sparq_replay.validate.bias import attach_to_frontier, validation_of

    if online:
        _online_frontier(log, runs_root, results, budgets, policy, out, jobs, ray, ray_cpus, force, fmt,
                         first_seeds=first_seeds, round_seeds=round_seeds, max_seeds=max_seeds, cubes=cubes,
                         sparq_tuning=str(sparq_tuning), screen=str(screen.resolve()) if screen else "",
                         design=design)
        return
    if curve_points < 1 or eval_episodes < 1:
        fail("--curve-points and --eval-episodes must be >= 1")
    chosen = seeds_or_count(seeds, n_seeds, 10)
    store = guarded(lambda: plan_frontier(log, runs_root, results, parse_list(budgets, float, "--budgets"),
                                          parse_list(policy, str, "--policy"), chosen, out, force,
                                          curve_points=curve_points, eval_episodes=eval_episodes,
                                          sparq_tuning=str(sparq_tuning), replay=str(replay)))
    found = guarded(lambda: validation_of(store.log_run_id, validation, results))
    with (interruptible(f"finished cells are kept in {store.folder}; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console(), "frontier cells") as bar):
        progress = cell_progress(bar, len(store.plan.cells()))
        _, summary = guarded(lambda: run_frontier(store, PoolRunner(pool, str(learner)), progress))
    if found is not None:
        summary = guarded(lambda: attach_to_frontier(store, summary, found))
    paths = save_chart(frontier_chart(summary), store.folder / "frontier")
    print_tables(frontier_tables(summary), fmt)
    (out_console() if fmt == "table" else err_console()).print(
        f"results: {store.folder}/ (frontier, summary, queries, curves .parquet); chart: "
        + ", ".join(str(p) for p in paths), highlight=False)


def _online_frontier(log: Path | None, runs_root: Path, results: Path, budgets: str, policy: str, out: Path | None,
                     jobs: int, ray: str | None, ray_cpus: int, force: bool, fmt: OutputFormat, **settings: object) -> None:
    """``frontier --online``: online cells, seeds in rounds until decided."""
    from sparq_replay.charts import frontier_chart, save_chart
    from sparq_replay.online_frontier import default_folder, plan_online_frontier, run_online_frontier
    from sparq_replay.querying.registry import is_causal
    from sparq_replay.tables import online_frontier_tables

    names = parse_list(policy, str, "--policy")
    if policy == ALL_POLICIES:  # the replay's default set less what cannot run online
        names = tuple(p for p in names if is_causal(p))
    plan, replay_log = guarded(lambda: plan_online_frontier(log, runs_root, parse_list(budgets, float, "--budgets"),
                                                            names, **settings))
    folder = out or default_folder(plan.log_run_id, results)
    with (interruptible(f"finished online runs are kept in {folder}; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        result = guarded(lambda: run_online_frontier(plan, replay_log, folder, pool, force, labelled(bar)))
    paths = save_chart(frontier_chart(result.summary, source="online" if result.design == "sequential"
                                      else "online-fixed"), Path(folder) / "frontier")
    print_tables(online_frontier_tables(result, plan), str(fmt))
    (out_console() if fmt == "table" else err_console()).print(
        f"results: {folder}/ (runs, summary, verdicts .parquet); chart: " + ", ".join(str(p) for p in paths),
        highlight=False)


@app.command()
def explain(
    log: LogOption = None,
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    frontier_dir: Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder whose cells are "
                                                      "reused (default: the log's frontier under --results, if it "
                                                      "exists).")] = None,
    out: OutOption = None,
    budgets: Annotated[str | None, typer.Option("--budgets", help="The budgets to explain, % (default: the "
                                                "frontier's, else 5,10,20).")] = None,
    seeds: SeedsOption = None,
    n_seeds: NSeedsOption = None,
    scenarios: Annotated[str, typer.Option("--scenarios", help="Counter-scenarios to run, e.g. a,b,c,d (each "
                                           "about 4 minutes on 2 cores; e, the aim point observed, runs 8 online "
                                           "runs a seed); none by default.")] = "",
    sweep: Annotated[str, typer.Option("--sweep", help="The boundary sweep's axes: rarity, budget, shift, noise "
                                       "(comma-separated, or 'all'); none by default. Each point collects or reuses a "
                                       "2,000-step log and runs 4 cells a seed (use 10 seeds, 3 is rough) and a "
                                       "ceiling search of 16 cells plus 3 a seed.")] = "",
    jobs: JobsOption = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    window: Annotated[int, typer.Option("--window", help="W: steps per window for the temporal measures.")] = 100,
    grid_points: Annotated[int, typer.Option("--grid-points", help="Label counts on the log grid.")] = 7,
    headroom_points: Annotated[int, typer.Option("--headroom-points", help="Budgets at and below n95.")] = 2,
    eval_episodes: EvalEpisodesOption = 50,
    interventions: Annotated[int, typer.Option("--interventions", help="Online interventions (where labels go: "
                                               "attempt, time in training, SPARQ's placement) with N seeds an arm "
                                               "(9 arms; use 10); 0: not run.")] = 0,
    intervention_budget: Annotated[float, typer.Option("--intervention-budget", help="The interventions' budget, "
                                                       "% of steps.")] = 10.0,
    online_counterparts: Annotated[int, typer.Option("--online-counterparts", help="Label efficiency, placement "
                                                     "headroom and forgetting measured again by online runs, N "
                                                     "seeds a cell (use 10), beside the replay's; 0: not run.")] = 0,
) -> None:
    """Measure why Random does so well on this task, and where it stops; writes an offline HTML/Markdown report."""
    from sparq_replay.explain.run import explain as run_explain
    from sparq_replay.explain.run import online_cost, plan_explain
    from sparq_replay.replay.runner import PoolRunner

    if window < 1 or grid_points < 2 or headroom_points < 1 or eval_episodes < 1 or min(interventions,
                                                                                       online_counterparts) < 0:
        fail("--window, --headroom-points and --eval-episodes must be >= 1, --grid-points >= 2, --interventions "
             "and --online-counterparts >= 0")
    requested = parse_list(budgets, float, "--budgets") if budgets else None
    chosen = seeds_or_count(seeds, n_seeds, 3)
    opts, replay_log = guarded(lambda: plan_explain(
        log, runs_root, results, frontier_dir, out, requested, chosen, scenarios=scenarios, sweep=sweep,
        grid_points=grid_points, headroom_points=headroom_points, window=window, eval_episodes=eval_episodes,
        interventions=interventions, intervention_budget=intervention_budget,
        online_counterparts=online_counterparts))
    if opts.intervention_seeds or opts.counterpart_seeds:
        err_console().print(online_cost(opts, replay_log), highlight=False)
    with (interruptible("finished cells are kept; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        report = guarded(lambda: run_explain(opts, replay_log, PoolRunner(pool), labelled(bar), pool))
    for f in report.findings:
        out_console().print(f"[bold]{f.title}[/bold]\n{f.sentence}\n", highlight=False)
    out_console().print("report: " + ", ".join(str(p) for p in report.paths.values()), highlight=False)


@app.command()
def validate(
    log: LogOption = None,
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    budgets: BudgetsOption = "5,10",
    policy: Annotated[str, typer.Option("--policy", "-p", help="Causal policies, comma-separated.")] = "random,always,sparq",
    seeds: SeedsOption = None,
    n_seeds: Annotated[int | None, typer.Option("--n-seeds", help="N seeds a side, counted from the log's seed + 1 "
                                                "(so that no fresh cube sequence is the log's).")] = None,
    cubes: Annotated[str, typer.Option("--cubes", help="Online runs on the log's cubes ('log': like with like) "
                                       "and/or on fresh cubes ('fresh': what a user predicts).")] = "log,fresh",
    replay: Annotated[str, typer.Option("--replay", help="Replay modes: 'logged' (the default replay), 'own' (own "
                                        "proposals simulated again from the logged states), 'own-actions' (own "
                                        "proposals, logged progress statistics).")] = "logged,own",
    sparq_tuning: TuningOption = SparqTuning.rate,
    last_k: Annotated[int, typer.Option("--last-k", help="The steadier outcome: mean over the last k evaluations.")] = 3,
    fresh_seeds: Annotated[int, typer.Option("--fresh-seeds", help="Online runs on fresh cubes for the first N "
                                             "seeds only (0: all).")] = 0,
    fresh_budgets: Annotated[str | None, typer.Option("--fresh-budgets", help="Online runs on fresh cubes at these "
                                                      "budgets only (default: every budget).")] = None,
    out: OutOption = None,
    jobs: JobsOption = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    force: ForceOption = False,
) -> None:
    """Measure the replay against online runs of the same policies, budgets and seeds; decompose its error."""
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.tables import validation_tables
    from sparq_replay.validate.run import plan_validation
    from sparq_replay.validate.run import validate as run_validate

    if last_k < 1 or fresh_seeds < 0:
        fail("--last-k must be >= 1, --fresh-seeds >= 0")
    chosen = seeds_or_count(seeds, n_seeds, 5)
    plan, replay_log, folder = guarded(lambda: plan_validation(
        log, runs_root, results, out, parse_list(policy, str, "--policy"), parse_list(budgets, float, "--budgets"),
        chosen, cubes=parse_list(cubes, str, "--cubes"), replays=parse_list(replay, str, "--replay"),
        sparq_tuning=str(sparq_tuning), last_k=last_k, fresh_seeds=fresh_seeds,
        fresh_budgets=parse_list(fresh_budgets, float, "--fresh-budgets") if fresh_budgets else ()))
    with (interruptible(f"finished cells and runs are kept in {folder}; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        result = guarded(lambda: run_validate(plan, replay_log, folder, PoolRunner(pool), pool, labelled(bar), force))
    print_tables(validation_tables(result.comparison, result.ranks), "table")
    out_console().print("report: " + ", ".join(str(p) for p in result.paths.values()), highlight=False)


@app.command()
def ceiling(
    log: LogOption = None,
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    budgets: Annotated[str, typer.Option("--budgets", help="Budgets in %, comma-separated.")] = "5,10",
    population: Annotated[int, typer.Option("--population", help="Placements drawn per generation.")] = 16,
    elite: Annotated[int, typer.Option("--elite", help="Best placements each generation refits to.")] = 4,
    generations: Annotated[int, typer.Option("--generations", help="Generations of the search.")] = 5,
    check_seeds: Annotated[int, typer.Option("--check-seeds", help="Fresh SAC seeds the winner is measured on "
                                             "again, paired with random.")] = 5,
    eval_episodes: EvalEpisodesOption = 50,
    out: OutOption = None,
    jobs: JobsOption = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
) -> None:
    """Search which steps should get the labels for the best held-out success (a measured, non-causal ceiling)."""
    from sparq_replay.explain.ceiling import plan_ceilings, search
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.tables import ceiling_tables

    if min(population, elite, generations, check_seeds, eval_episodes) < 1:
        fail("--population, --elite, --generations, --check-seeds and --eval-episodes must be >= 1")
    plans, replay_log = guarded(lambda: plan_ceilings(
        log, runs_root, results, out, parse_list(budgets, float, "--budgets"), check_seeds, population=population,
        elite=elite, generations=generations, eval_episodes=eval_episodes))
    with (interruptible("finished cells are kept; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        found = [guarded(lambda p=plan, f=folder: search(p, replay_log, PoolRunner(pool), f, labelled(bar)))
                 for plan, folder in plans]
    print_tables(ceiling_tables(found), "table")
    out_console().print("results: " + ", ".join(f"{folder}/" for _, folder in plans), highlight=False)


@app.command()
def check(
    paths: Annotated[list[Path] | None, typer.Argument(help="Runs, results folders, or folders holding them "
                                                      "(default: --runs and --results).")] = None,
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
) -> None:
    """Verify every run and results folder: checksums, sizes, row counts, step continuity, schema version."""
    from sparq_replay.log.check import check_paths

    targets = paths or [p for p in (runs_root, results) if p.exists()]
    if not targets:
        fail(f"nothing to check: no {runs_root}/ or {results}/ here; give a path")
    missing = [p for p in targets if not p.exists()]
    if missing:
        fail(f"{missing[0]} does not exist")
    report = check_paths(targets)
    for problem in report.problems:
        sys.stdout.write(f"problem: {problem}\n")
    sys.stdout.write(report.summary() + "\n")
    if not report.sound:
        raise typer.Exit(2)
    if report.runs + report.results == 0:
        fail(f"no runs or results folders in {', '.join(map(str, targets))}: nothing was checked")


@app.command()
def sql(
    query: Annotated[str, typer.Argument(help="SQL over the views runs, steps, episodes, evals, frontier, summary, "
                                         "queries, curves.")],
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    fmt: Annotated[SqlFormat, typer.Option("--format", "-f", help="table, csv, json or parquet.")] = SqlFormat.table,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Write to this file (never overwritten).")] = None,
) -> None:
    """Run a DuckDB query with every view registered; print a table or write CSV, JSON or Parquet."""
    import duckdb

    from sparq_replay.db import connect, holds_data
    from sparq_replay.export import write_result

    if fmt == "parquet" and output is None:
        fail("--format parquet needs --output FILE")
    if output is not None and output.exists():
        fail(f"{output} exists; choose another --output (nothing is overwritten)")
    if not holds_data(runs_root, results):
        fail(f"no runs in {runs_root} and no results in {results} (give --runs/--results or set "
             "SPARQ_RUNS/SPARQ_RESULTS)")
    try:
        rel = connect(runs_root, results).sql(query)
        table = rel.to_arrow_table() if rel is not None else None
    except duckdb.Error as err:
        fail(" ".join(str(err).split()))
    if table is None:
        out_console().print("ok (the statement returned no rows)")
        return
    text = write_result(table, str(fmt), output)
    if text is not None:
        out_console().print(text) if fmt == "table" else sys.stdout.write(text)


@app.command("table")
def paper_table_command(
    runs_root: RunsOption = RUNS,
    frontier: FrontierOption = None,
    campaign: CampaignOption = None,
    paper: Annotated[bool | None, typer.Option("--paper/--no-paper", help="The paper's published numbers beside "
                                               "ours (default: when the terminal is wide enough).")] = None,
    fmt: FormatOption = OutputFormat.table,
    old_from_frontier: OldFromFrontierOption = None,
) -> None:
    """The paper's Table 1 from online runs (mean and CI over seeds), beside the published numbers."""
    from sparq_replay.tables import frontier_table, online_table

    frontier = renamed(frontier, old_from_frontier, "table --from-frontier", "--frontier")
    width = out_console().width if fmt == "table" else 1000
    with_paper = paper if paper is not None else width >= 150
    if frontier is not None:
        print_tables(guarded(lambda: frontier_table(frontier, with_paper)), str(fmt))
        return
    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root} (give --runs or set SPARQ_RUNS)")
    print_tables(guarded(lambda: online_table(runs_root, campaign, with_paper)), str(fmt))


@app.command()
def plots(
    runs_root: RunsOption = RUNS,
    results: ResultsOption = RESULTS,
    out: Annotated[Path | None, typer.Option("--out", help="Folder for figure2a/figure2b .html and .png (default: "
                                             "plots under --results).")] = None,
    frontier: Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder: also draw each "
                                                  "policy's online curve beside its replay cells' (figure2a-replay).")] = None,
    campaign: CampaignOption = None,
) -> None:
    """Figure 2a (success vs timesteps) and 2b (queries per episode vs timesteps) from online runs."""
    from sparq_replay.charts import write_paper_figures
    from sparq_replay.cohorts import choose

    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root} (give --runs or set SPARQ_RUNS)")
    if frontier is not None and not frontier.is_dir():
        fail(f"no frontier results folder {frontier}")
    cohort = guarded(lambda: choose(runs_root, campaign))
    paths = guarded(lambda: write_paper_figures(runs_root, out or results / "plots", frontier, cohort.run_ids))
    out_console().print(f"runs: {cohort.label}\nwrote " + ", ".join(str(p) for p in paths), highlight=False)


app.command()(label)
app.command()(relabel)
app.command()(teacher)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point. A usage error (unknown option or command, a value of the wrong type) is one
    line, ``error: ...``, and exit 2, like every other bad input."""
    try:
        code = app(argv, prog_name="sparq-replay", standalone_mode=False)
    except typer.TyperException as err:  # the parser's errors (click's, as typer ships them)
        if type(err).__name__ == "NoArgsIsHelpError":  # bare ``sparq-replay``: the help, as click would show it
            sys.stdout.write(err.format_message() + "\n")
            sys.exit(2)
        message = " ".join(err.format_message().split()).replace("Value error, ", "")
        err_console().print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Abort:
        sys.exit(130)
    code = code if isinstance(code, int) else 0
    if code == 0:
        flush_notices()
    sys.exit(code)
