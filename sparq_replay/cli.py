"""The ``sparq-replay`` command line: typer commands that parse, build library objects, call them, format.

No logic lives here. Every expected failure (bad option, bad config, bad log) is a one-line ``error: ...`` on
stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from sparq_replay.cli_support import (
    FormatOption,
    LogOption,
    OutOption,
    RayCpusOption,
    RayOption,
    RunsRootOption,
    check_format,
    err_console,
    fail,
    guarded,
    labelled,
    out_console,
    parse_list,
    print_tables,
    progress_bar,
    task_pool,
)
from sparq_replay.learners.base import LEARNERS
from sparq_replay.querying.registry import resolve
from sparq_replay.querying.tuning import SPARQ_TUNINGS
from sparq_replay.replay.cell import REPLAY_MODES
from sparq_replay.replay.frontier import DEFAULT_POLICIES
from sparq_replay.stats import format_interval

app = typer.Typer(help="Dense HiL-RL logs for SPARQ cube picking, replayable under any query policy and budget.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


@app.command()
def collect(
    config: Annotated[Path | None, typer.Option("--config", "-c", help="Campaign TOML (e.g. campaigns/quick.toml).")] = None,
    policy: Annotated[str | None, typer.Option("--policy", "-p", help="Query policies, comma-separated (registry "
                                               "names or module:Class).")] = None,
    steps: Annotated[int | None, typer.Option("--steps", "-n", help="Steps per run (overrides the config).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="One seed (shorthand for --seeds S).")] = None,
    seeds: Annotated[str | None, typer.Option("--seeds", help="Seeds, comma-separated: one run per policy and seed.")] = None,
    budget: Annotated[float | None, typer.Option("--budget", "-b", help="Hard query budget, % of steps, in [0, 100]; "
                                                 "sets the policy at that budget as the frontier's cell at it "
                                                 "(random p = b/100, SPARQ's C by --sparq-tuning).")] = None,
    sparq_tuning: Annotated[str, typer.Option("--sparq-tuning", help="With --budget: 'rate' (C = round(100/b) - 1, "
                                              "the paper's rule) or 'fixed' (the config's C).")] = "rate",
    cube_seed: Annotated[int | None, typer.Option("--cube-seed", help="Seed of the cube sequence for every run "
                                                  "(default: each run's own seed).")] = None,
    out: OutOption = Path("runs"),
    resume: Annotated[bool, typer.Option("--resume", help="Continue interrupted runs from their last checkpoint.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace existing run folders.")] = False,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Runs in parallel (one process and torch thread each).")] = 1,
    branch_worker: Annotated[bool | None, typer.Option("--branch-worker/--inline-branch", help="Simulate the "
                                                       "counterfactual branch in a second process per run (the same "
                                                       "log; default: when a core is free for it).")] = None,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
) -> None:
    """Train SAC with a query policy, consulting the oracle at every step, and log both branches to Parquet."""
    from sparq_replay.campaign import campaign_from, run_campaign

    if seed is not None and seeds is not None:
        fail("give --seed or --seeds, not both")
    if resume and force:
        fail("give --resume or --force, not both")
    if jobs < 1:
        fail(f"--jobs must be >= 1, got {jobs}")
    seed_list = (seed,) if seed is not None else parse_list(seeds, int, "--seeds") if seeds is not None else None
    policies = parse_list(policy, str, "--policy") if policy is not None else None
    if sparq_tuning not in SPARQ_TUNINGS:
        fail(f"--sparq-tuning must be one of {', '.join(SPARQ_TUNINGS)}, got {sparq_tuning!r}")
    campaign = guarded(lambda: campaign_from(config, policies, steps, seed_list, budget, sparq_tuning, cube_seed))
    try:
        with task_pool(jobs, ray, ray_cpus) as pool:
            manifests = guarded(lambda: run_campaign(campaign, out, resume=resume, force=force, console=err_console(),
                                                     pool=pool, branch_worker=branch_worker))
    except KeyboardInterrupt:
        err_console().print("interrupted: unfinished runs are marked 'interrupted'; continue them with --resume")
        raise typer.Exit(130) from None
    table = Table(title="collected runs")
    for col in ("run", "status", "steps", "train success", "held-out success", "queries"):
        table.add_column(col)
    for m in manifests:
        table.add_row(*_run_cells(out / m.run_id))
    out_console().print(table)


def _run_cells(run_dir: Path) -> list[str]:
    from sparq_replay.summary import run_summary

    s = run_summary(run_dir)
    held = "-" if s.eval_success is None else f"{s.eval_success:.3f}"
    return [s.run_id, s.status, f"{s.steps_done}/{s.steps_target}", f"{s.train_success:.3f}", held, str(s.queries)]


@app.command()
def runs(out: OutOption = Path("runs")) -> None:
    """List the runs under --out with status, steps and success."""
    from sparq_replay.log.reader import list_runs

    if not out.is_dir():
        fail(f"no runs folder {out}")
    found = list_runs(out)
    table = Table(title=f"runs in {out}")
    for col in ("run", "status", "steps", "train success", "held-out success", "queries"):
        table.add_column(col)
    for run in found:
        table.add_row(*_run_cells(run.path))
    out_console().print(table if found else f"no runs in {out}")


@app.command()
def frontier(
    budgets: Annotated[str, typer.Option("--budgets", help="Budgets in % of the log's steps, comma-separated, "
                                         "each in (0, 100].")] = "5,10,20",
    log: LogOption = None,
    runs_root: RunsRootOption = Path("runs"),
    policy: Annotated[str, typer.Option("--policy", "-p", help="Policies, comma-separated (registry names or "
                                        "module:Class).")] = ",".join(DEFAULT_POLICIES),
    seeds: Annotated[int, typer.Option("--seeds", help="Seeds per (policy, budget); CIs are over these.")] = 10,
    out: Annotated[Path | None, typer.Option("--out", help="Results folder (default results/frontier-<log run>).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Cells in parallel (default: the number of cores).")] = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    curve_points: Annotated[int, typer.Option("--curve-points", help="Evaluations per cell (the last is final).")] = 4,
    eval_episodes: Annotated[int, typer.Option("--eval-episodes", help="Held-out cubes per evaluation.")] = 50,
    sparq_tuning: Annotated[str, typer.Option("--sparq-tuning", help="'rate': cooldown C = round(100/b) - 1 so "
                                              "SPARQ's rate tracks b (the paper's rule); 'fixed': the log's C.")] = "rate",
    force: Annotated[bool, typer.Option("--force", help="Reuse --out even if it holds other settings.")] = False,
    learner: Annotated[str, typer.Option("--learner", help="'batched': every cell's SAC trained at once in stacked "
                                         "tensors, bit-equal to SB3's; 'sb3': one stable-baselines3 SAC per cell "
                                         "(the reference).")] = "batched",
    replay: Annotated[str, typer.Option("--replay", help="What an unqueried step executes: 'logged' (the log's "
                                        "learner branch, fast) or 'own' (each cell's own proposal, simulated again "
                                        "from the logged state: closer to online runs, about 10 ms of physics per "
                                        "cell-step; see docs/fidelity.md).")] = "logged",
    fmt: FormatOption = "table",
    validation: Annotated[Path | None, typer.Option("--validation", help="A validate folder of this log whose "
                                                    "measured replay bias the outputs carry (default: "
                                                    "results/validate-<log run> if it exists).")] = None,
) -> None:
    """Replay a log under every policy and budget, retrain SAC per cell, and map the success-vs-budget front."""
    from sparq_replay.charts import frontier_chart, save_chart
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, default_folder, run_frontier, validate_budgets
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.replay.stream import resolve_log
    from sparq_replay.tables import frontier_tables
    from sparq_replay.validate.bias import attach_to_frontier, validation_of

    budget_values = guarded(lambda: validate_budgets(parse_list(budgets, float, "--budgets")))
    policies = parse_list(policy, str, "--policy")
    guarded(lambda: [resolve(p) for p in policies])
    if seeds < 1:
        fail(f"--seeds must be >= 1, got {seeds}")
    if sparq_tuning not in SPARQ_TUNINGS:
        fail(f"--sparq-tuning must be one of {', '.join(SPARQ_TUNINGS)}, got {sparq_tuning!r}")
    if learner not in LEARNERS:
        fail(f"--learner must be one of {', '.join(LEARNERS)}, got {learner!r}")
    if replay not in REPLAY_MODES:
        fail(f"--replay must be one of {', '.join(REPLAY_MODES)}, got {replay!r}")
    check_format(fmt)
    if curve_points < 1 or eval_episodes < 1:
        fail("--curve-points and --eval-episodes must be >= 1")
    log_dir, replay_log = guarded(lambda: resolve_log(log, runs_root))
    if replay != "logged" and not replay_log.has_state:
        fail(f"--replay {replay} needs a log with the pre-attempt state (schema 2); {log_dir} is version "
             f"{replay_log.run.manifest.schema_version}")
    plan = FrontierPlan.for_log(log_dir, replay_log, budget_values, policies, seeds, curve_points=curve_points,
                                eval_episodes=eval_episodes, sparq_tuning=sparq_tuning, replay=replay)
    folder = out or default_folder(replay_log.run.manifest.run_id)
    validation = guarded(lambda: validation_of(replay_log.run.manifest.run_id, validation))
    store = guarded(lambda: FrontierStore(folder, plan, replay_log, force=force))
    console = err_console()
    with task_pool(jobs, ray, ray_cpus) as pool, progress_bar(console, "frontier cells") as bar:
        task = bar.add_task("cells", total=len(plan.cells()), last="", start=0)

        def progress(done: int, total: int, spec: object) -> None:
            if spec is None:  # before the first cell: those a resumed frontier already has
                bar.update(task, completed=done, start=done)
            else:
                bar.update(task, completed=done, last=getattr(spec, "cell_id", ""))

        try:
            _, summary = guarded(lambda: run_frontier(store, PoolRunner(pool, learner), progress))
        except KeyboardInterrupt:
            console.print(f"interrupted: finished cells are kept in {folder}; run the same command to resume")
            raise typer.Exit(130) from None
    if validation is not None:
        summary = guarded(lambda: attach_to_frontier(store, summary, validation))
    paths = save_chart(frontier_chart(summary), folder / "frontier")
    print_tables(frontier_tables(summary), fmt)
    (out_console() if fmt == "table" else err_console()).print(
        f"results: {folder}/ (frontier, summary, queries, curves .parquet); chart: " + ", ".join(str(p) for p in paths))


@app.command()
def explain(
    log: LogOption = None,
    runs_root: RunsRootOption = Path("runs"),
    frontier_dir: Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder whose cells are "
                                                      "reused (default: results/frontier-<log run> if it exists).")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Report folder (default results/explain-<log run>).")] = None,
    budgets: Annotated[str | None, typer.Option("--budgets", help="The budgets to explain, % (default: the "
                                                "frontier's, else 5,10,20).")] = None,
    seeds: Annotated[int, typer.Option("--seeds", help="Seeds per cell.")] = 3,
    scenarios: Annotated[str, typer.Option("--scenarios", help="Counter-scenarios to run, e.g. a,b,c,d (each "
                                           "about 4 minutes on 2 cores; e, the aim point observed, runs 8 online "
                                           "runs a seed); none by default.")] = "",
    sweep: Annotated[str, typer.Option("--sweep", help="The boundary sweep's axes: rarity, budget, shift, noise "
                                       "(comma-separated, or 'all'); none by default. Each point collects or reuses a "
                                       "2,000-step log and runs 4 cells a seed (--seeds; use 10, 3 is rough) and a "
                                       "ceiling search of 16 cells plus 3 a seed.")] = "",
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Cells in parallel (default: the number of cores).")] = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    window: Annotated[int, typer.Option("--window", help="W: steps per window for the temporal measures.")] = 100,
    grid_points: Annotated[int, typer.Option("--grid-points", help="Label counts on the log grid.")] = 7,
    headroom_points: Annotated[int, typer.Option("--headroom-points", help="Budgets at and below n95.")] = 2,
    eval_episodes: Annotated[int, typer.Option("--eval-episodes", help="Held-out cubes per evaluation.")] = 50,
) -> None:
    """Measure why Random does so well on this task, and where it stops; writes an offline HTML/Markdown report."""
    from sparq_replay.explain.run import AXES, ONLINE_SCENARIOS, SCENARIOS, resolve_options
    from sparq_replay.explain.run import explain as run_explain
    from sparq_replay.replay.frontier import validate_budgets
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.replay.stream import resolve_log

    keys = tuple(k for k in scenarios.split(",") if k) if scenarios else ()
    unknown = [k for k in keys if k not in SCENARIOS and k not in ONLINE_SCENARIOS]
    if unknown:
        fail(f"unknown scenario {unknown[0]!r} (known: {', '.join([*SCENARIOS, *ONLINE_SCENARIOS])})")
    axes = tuple(AXES) if sweep == "all" else tuple(a for a in sweep.split(",") if a) if sweep else ()
    unknown = [a for a in axes if a not in AXES]
    if unknown:
        fail(f"unknown sweep axis {unknown[0]!r} (known: {', '.join(AXES)}, or all)")
    if seeds < 1 or window < 1 or grid_points < 2 or headroom_points < 1 or eval_episodes < 1:
        fail("--seeds, --window, --headroom-points and --eval-episodes must be >= 1, --grid-points >= 2")
    requested = guarded(lambda: validate_budgets(parse_list(budgets, float, "--budgets"))) if budgets else None
    log_dir, replay_log = guarded(lambda: resolve_log(log, runs_root))
    opts = guarded(lambda: resolve_options(log_dir, replay_log, frontier_dir, out, requested, seeds,
                                           grid_points=grid_points, headroom_points=headroom_points, window=window,
                                           eval_episodes=eval_episodes, scenarios=keys, sweep=axes))
    console = err_console()
    with task_pool(jobs, ray, ray_cpus) as pool, progress_bar(console) as bar:
        progress = labelled(bar)
        try:
            report = guarded(lambda: run_explain(opts, replay_log, PoolRunner(pool), progress, pool))
        except KeyboardInterrupt:
            console.print("interrupted: finished cells are kept; run the same command to resume")
            raise typer.Exit(130) from None
    for f in report.findings:
        out_console().print(f"[bold]{f.title}[/bold]\n{f.sentence}\n", highlight=False)
    out_console().print("report: " + ", ".join(str(p) for p in report.paths.values()))


@app.command()
def validate(
    log: LogOption = None,
    runs_root: RunsRootOption = Path("runs"),
    budgets: Annotated[str, typer.Option("--budgets", help="Budgets in %, comma-separated.")] = "5,10",
    policy: Annotated[str, typer.Option("--policy", "-p", help="Causal policies, comma-separated.")] = "random,always,sparq",
    seeds: Annotated[int, typer.Option("--seeds", help="Seeds a side (the log's seed + 1, + 2, ...).")] = 5,
    cubes: Annotated[str, typer.Option("--cubes", help="Online runs on the log's cubes ('log': like with like) "
                                       "and/or on fresh cubes ('fresh': what a user predicts).")] = "log,fresh",
    replay: Annotated[str, typer.Option("--replay", help="Replay modes: 'logged' (the default replay), 'own' (own "
                                        "proposals simulated again from the logged states), 'own-actions' (own "
                                        "proposals, logged progress statistics).")] = "logged,own",
    sparq_tuning: Annotated[str, typer.Option("--sparq-tuning", help="'rate' or 'fixed', on both sides.")] = "rate",
    last_k: Annotated[int, typer.Option("--last-k", help="The steadier outcome: mean over the last k evaluations.")] = 3,
    fresh_seeds: Annotated[int, typer.Option("--fresh-seeds", help="Online runs on fresh cubes for the first N "
                                             "seeds only (0: all; they answer a second question at the same cost "
                                             "per run).")] = 0,
    fresh_budgets: Annotated[str | None, typer.Option("--fresh-budgets", help="Online runs on fresh cubes at these "
                                                      "budgets only (default: every budget).")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Folder (default results/validate-<log run>).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Runs and cell walks in parallel (default: cores).")] = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
    force: Annotated[bool, typer.Option("--force", help="Reuse --out even if it holds other settings.")] = False,
) -> None:
    """Measure the replay against online runs of the same policies, budgets and seeds; decompose its error."""

    from sparq_replay.replay.frontier import validate_budgets
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.replay.stream import resolve_log
    from sparq_replay.validate.plan import ValidationPlan, default_folder
    from sparq_replay.validate.run import validate as run_validate

    budget_values = guarded(lambda: validate_budgets(parse_list(budgets, float, "--budgets")))
    if seeds < 1 or last_k < 1 or jobs < 0 or fresh_seeds < 0:
        fail("--seeds and --last-k must be >= 1, --jobs and --fresh-seeds >= 0")
    if sparq_tuning not in SPARQ_TUNINGS:
        fail(f"--sparq-tuning must be one of {', '.join(SPARQ_TUNINGS)}, got {sparq_tuning!r}")
    log_dir, replay_log = guarded(lambda: resolve_log(log, runs_root))
    plan = guarded(lambda: ValidationPlan.for_log(
        log_dir, replay_log, parse_list(policy, str, "--policy"), budget_values, seeds,
        cubes=parse_list(cubes, str, "--cubes"), replays=parse_list(replay, str, "--replay"),
        sparq_tuning=sparq_tuning, last_k=last_k, fresh_seeds=fresh_seeds,
        fresh_budgets=parse_list(fresh_budgets, float, "--fresh-budgets") if fresh_budgets else ()))
    folder = out or default_folder(replay_log.run.manifest.run_id)
    console = err_console()
    with task_pool(jobs, ray, ray_cpus) as pool, progress_bar(console) as bar:
        progress = labelled(bar)
        try:
            result = guarded(lambda: run_validate(plan, replay_log, folder, PoolRunner(pool), pool, progress, force))
        except KeyboardInterrupt:
            console.print(f"interrupted: finished cells and runs are kept in {folder}; run the same command to resume")
            raise typer.Exit(130) from None
    table = Table(title="replay against online runs (final held-out success; replay - online paired by seed)")
    for col in ("replay", "cubes", "policy", "budget %", "online [95% CI]", "replay [95% CI]", "difference [95% CI]",
                "verdict", "seeds"):
        table.add_column(col)
    for r in result.comparison:
        if r["outcome"] == "final":
            table.add_row(r["replay"], r["cubes"], r["policy"], f"{r['budget_pct']:g}",
                          format_interval(r["online"], r["online_ci_low"], r["online_ci_high"]),
                          format_interval(r["replay_mean"], r["replay_ci_low"], r["replay_ci_high"]),
                          format_interval(r["diff"], r["diff_ci_low"], r["diff_ci_high"], signed=True), r["verdict"],
                          str(r["paired_seeds"]))
    out_console().print(table)
    for r in result.ranks:
        if r["outcome"] == "final":
            out_console().print(f"{r['replay']}, {r['cubes']} cubes, {r['budget_pct']:g} %: Kendall tau "
                                f"{r['kendall_tau']:+.2f}; online {r['order_online']}; replay {r['order_replay']}",
                                highlight=False)
    out_console().print("report: " + ", ".join(str(p) for p in result.paths.values()), highlight=False)


@app.command()
def ceiling(
    log: LogOption = None,
    runs_root: RunsRootOption = Path("runs"),
    budgets: Annotated[str, typer.Option("--budgets", help="Budgets in %, comma-separated.")] = "5,10",
    population: Annotated[int, typer.Option("--population", help="Placements drawn per generation.")] = 16,
    elite: Annotated[int, typer.Option("--elite", help="Best placements each generation refits to.")] = 4,
    generations: Annotated[int, typer.Option("--generations", help="Generations of the search.")] = 5,
    check_seeds: Annotated[int, typer.Option("--check-seeds", help="Fresh SAC seeds the winner is measured on "
                                             "again, paired with random.")] = 5,
    eval_episodes: Annotated[int, typer.Option("--eval-episodes", help="Held-out cubes per evaluation.")] = 50,
    out: Annotated[Path | None, typer.Option("--out", help="Folder (default results/ceiling-<log run>).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Cells in parallel (default: the number of cores).")] = 0,
    ray: RayOption = None,
    ray_cpus: RayCpusOption = 1,
) -> None:
    """Search which steps should get the labels for the best held-out success (a measured, non-causal ceiling)."""
    from sparq_replay.explain.ceiling import CeilingPlan, default_folder, search
    from sparq_replay.replay.frontier import validate_budgets
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.replay.stream import resolve_log

    budget_values = guarded(lambda: validate_budgets(parse_list(budgets, float, "--budgets")))
    if min(population, elite, generations, check_seeds, eval_episodes) < 1:
        fail("--population, --elite, --generations, --check-seeds and --eval-episodes must be >= 1")
    log_dir, replay_log = guarded(lambda: resolve_log(log, runs_root))
    plans = [guarded(lambda b=b: CeilingPlan.for_log(log_dir, replay_log, b, check_seeds, population=population,
                                                      elite=elite, generations=generations,
                                                      eval_episodes=eval_episodes)) for b in budget_values]
    run_id = replay_log.run.manifest.run_id
    results = []
    console = err_console()
    with task_pool(jobs, ray, ray_cpus) as pool, progress_bar(console) as bar:
        progress = labelled(bar)
        try:
            for plan in plans:
                folder = (out / f"b{plan.budget_pct:g}") if out else default_folder(run_id, plan.budget_pct)
                results.append((folder, guarded(lambda p=plan, f=folder: search(p, replay_log, PoolRunner(pool), f,
                                                                              progress))))
        except KeyboardInterrupt:
            console.print("interrupted: finished cells are kept; run the same command to resume")
            raise typer.Exit(130) from None
    table = Table(title="searched placement ceiling (non-causal), measured again on fresh seeds")
    for col in ("budget %", "labels", "random", "best - random", "final mean - random", "search best", "cells",
                "seeds"):
        table.add_column(col)
    for _, r in results:
        table.add_row(f"{r.budget_pct:g}", str(r.labels), format_interval(*r.random),
                      format_interval(*r.best_minus_random, signed=True), format_interval(*r.mean_minus_random, signed=True),
                      f"{r.search_best:.2f}", str(r.cells), str(r.seeds))
    out_console().print(table)
    for folder, r in results:
        out_console().print(f"{r.sentence()}\nresults: {folder}/", highlight=False)


@app.command()
def check(
    paths: Annotated[list[Path] | None, typer.Argument(help="Runs, results folders, or folders holding them "
                                                      "(default: runs/ and results/).")] = None,
) -> None:
    """Verify every run and results folder: checksums, sizes, row counts, step continuity, schema version."""
    from sparq_replay.log.check import check_paths

    targets = paths or [p for p in (Path("runs"), Path("results")) if p.exists()]
    if not targets:
        fail("nothing to check: no runs/ or results/ here; give a path")
    report = check_paths(targets)
    for problem in report.problems:
        sys.stdout.write(f"problem: {problem}\n")
    sys.stdout.write(report.summary() + "\n")
    if not report.sound:
        raise typer.Exit(2)


RunsOption = Annotated[Path, typer.Option("--runs", help="Folder of runs (one sub-folder per run).")]
ResultsOption = Annotated[Path, typer.Option("--results", help="Folder of frontier results folders.")]


@app.command()
def sql(
    query: Annotated[str, typer.Argument(help="SQL over the views runs, steps, episodes, evals, frontier, queries, curves.")],
    runs_root: RunsOption = Path("runs"),
    results: ResultsOption = Path("results"),
    fmt: Annotated[str, typer.Option("--format", "-f", help="table, csv, json or parquet.")] = "table",
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Write to this file (never overwritten).")] = None,
) -> None:
    """Run a DuckDB query with every view registered; print a table or write CSV, JSON or Parquet."""
    import duckdb

    from sparq_replay.db import connect
    from sparq_replay.export import write_result

    if fmt not in ("table", "csv", "json", "parquet"):
        fail(f"--format must be table, csv, json or parquet, got {fmt!r}")
    if fmt == "parquet" and output is None:
        fail("--format parquet needs --output FILE")
    if output is not None and output.exists():
        fail(f"{output} exists; choose another --output (nothing is overwritten)")
    con = connect(runs_root, results)
    try:
        rel = con.sql(query)
        table = rel.to_arrow_table() if rel is not None else None
    except duckdb.Error as err:
        fail(" ".join(str(err).split()))
    if table is None:
        out_console().print("ok (the statement returned no rows)")
        return
    text = write_result(table, fmt, output)
    if text is not None:
        out_console().print(text) if fmt == "table" else sys.stdout.write(text)


@app.command("table")
def paper_table_command(
    runs_root: RunsOption = Path("runs"),
    results: ResultsOption = Path("results"),
    from_frontier: Annotated[Path | None, typer.Option("--from-frontier", help="A frontier results folder: the "
                                                       "table from its replay cells instead of online runs.")] = None,
    fmt: FormatOption = "table",
) -> None:
    """The paper's Table 1 from online runs (mean and CI over seeds), beside the published numbers."""
    from sparq_replay.db import connect
    from sparq_replay.paper import frontier_for_table, online_runs, summarise_online
    from sparq_replay.tables import paper_table

    check_format(fmt)
    if from_frontier is not None:
        summary = guarded(lambda: frontier_for_table(from_frontier))
        print_tables(paper_table(summary, f"Table 1 from replay cells: {from_frontier}"), fmt)
        return
    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root}")
    rows = online_runs(connect(runs_root, results))
    if not rows:
        fail(f"no complete online runs with evaluations in {runs_root} (sparq-replay collect --policy ...)")
    steps = sorted({r["steps"] for r in rows})
    print_tables(paper_table(summarise_online(rows), f"Table 1 from online runs in {runs_root} "
                             f"({', '.join(map(str, steps))} steps per run)"), fmt)


@app.command()
def plots(
    runs_root: RunsOption = Path("runs"),
    out: Annotated[Path, typer.Option("--out", help="Folder for figure2a/figure2b .html and .png.")] = Path("results/plots"),
    frontier: Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder: also draw each "
                                                  "policy's online curve beside its replay cells' (figure2a-replay).")] = None,
) -> None:
    """Figure 2a (success vs timesteps) and 2b (queries per episode vs timesteps) from online runs."""
    from sparq_replay.charts import write_paper_figures

    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root}")
    if frontier is not None and not frontier.is_dir():
        fail(f"no frontier results folder {frontier}")
    paths = guarded(lambda: write_paper_figures(runs_root, out, frontier))
    out_console().print("wrote " + ", ".join(str(p) for p in paths))


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point. A usage error (unknown option or command, a value of the wrong type) is one
    line, ``error: ...``, and exit 2, like every other bad input."""
    try:
        code = app(argv, prog_name="sparq-replay", standalone_mode=False)
    except typer.TyperException as err:  # the parser's errors (click's, as typer ships them)
        if type(err).__name__ == "NoArgsIsHelpError":  # bare ``sparq-replay``: the help, as click would show it
            sys.stdout.write(err.format_message() + "\n")
            sys.exit(2)
        err_console().print(f"error: {' '.join(err.format_message().split())}", markup=False, highlight=False,
                            soft_wrap=True)
        sys.exit(2)
    except typer.Abort:
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)
