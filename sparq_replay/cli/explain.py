"""``explain`` (why Random does so well on this task, and where it stops) and ``ceiling`` (the best placement of
the labels, a measured non-causal ceiling)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.frontier import AttemptDrawsOption
from sparq_replay.cli.words import (
    RESULTS,
    RUNS,
    EvalEpisodesOption,
    JobsOption,
    LogOption,
    NSeedsOption,
    OutOption,
    RayCpusOption,
    RayOption,
    ResultsOption,
    RunsOption,
    SeedsOption,
    err_console,
    fail,
    guarded,
    interruptible,
    labelled,
    out_console,
    parse_list,
    print_tables,
    progress_bar,
    seeds_or_count,
    task_pool,
)
from sparq_replay.config import DEFAULT_EVAL_EPISODES
from sparq_replay.replay.terms import DEFAULT_ATTEMPT_DRAWS, FrontierReplay

ReusedFrontierOption = Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder whose cells "
                                                           "are reused (default: the log's frontier under --results, "
                                                           "if it exists).")]
ExplainBudgetsOption = Annotated[str | None, typer.Option("--budgets", help="The budgets to explain, % (default: the "
                                                          "frontier's, else 5,10,20).")]
ScenariosOption = Annotated[str, typer.Option("--scenarios", help="Counter-scenarios to run, e.g. a,b,c,d (each "
                                              "about 4 minutes on 2 cores; e, the aim point observed, runs 8 online "
                                              "runs a seed); none by default.")]
SweepOption = Annotated[str, typer.Option("--sweep", help="The boundary sweep's axes: rarity, budget, shift, noise "
                                          "(comma-separated, or 'all'); none by default. Each point collects or reuses "
                                          "a 2,000-step log and runs 4 cells a seed (use 10 seeds, 3 is rough) and a "
                                          "ceiling search of 16 cells plus 3 a seed.")]
WindowOption = Annotated[int, typer.Option("--window", help="W: steps per window for the temporal measures.")]
GridPointsOption = Annotated[int, typer.Option("--grid-points", help="Label counts on the log grid.")]
HeadroomPointsOption = Annotated[int, typer.Option("--headroom-points", help="Budgets at and below n95.")]
InterventionsOption = Annotated[int, typer.Option("--interventions", help="Online interventions (where labels go: "
                                                  "attempt, time in training, SPARQ's placement) with N seeds an arm "
                                                  "(9 arms; use 10); 0: not run.")]
InterventionBudgetOption = Annotated[float, typer.Option("--intervention-budget", help="The interventions' budget, "
                                                         "% of steps.")]
ExplainReplayOption = Annotated[FrontierReplay, typer.Option("--replay", help="The replay of the causal cells: "
                                                           "'chain' (each cell lives its own episodes: the faithful "
                                                           "replay), 'logged' or 'own'. Hindsight's headroom and "
                                                           "SPARQ's anatomy read the log's steps and stay logged under "
                                                           "the chain; each sentence names its replay.")]
CounterpartsOption = Annotated[int, typer.Option("--online-counterparts", help="Label efficiency, placement headroom "
                                                 "and forgetting measured again by online runs, N seeds a cell (use "
                                                 "10), beside the replay's; 0: not run.")]


@app.command()
def explain(log: LogOption = None, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS,
            frontier_dir: ReusedFrontierOption = None, out: OutOption = None, budgets: ExplainBudgetsOption = None,
            seeds: SeedsOption = None, n_seeds: NSeedsOption = None, scenarios: ScenariosOption = "",
            sweep: SweepOption = "", jobs: JobsOption = 0, ray: RayOption = None, ray_cpus: RayCpusOption = 1,
            window: WindowOption = 100, grid_points: GridPointsOption = 7, headroom_points: HeadroomPointsOption = 2,
            eval_episodes: EvalEpisodesOption = DEFAULT_EVAL_EPISODES, interventions: InterventionsOption = 0,
            intervention_budget: InterventionBudgetOption = 10.0, online_counterparts: CounterpartsOption = 0,
            replay: ExplainReplayOption = FrontierReplay.CHAIN,
            attempt_draws: AttemptDrawsOption = DEFAULT_ATTEMPT_DRAWS) -> None:
    """Measure why Random does so well on this task, and where it stops; writes an offline HTML/Markdown report."""
    from sparq_replay.explain.run import ExplainRequest, online_cost, plan_explain
    from sparq_replay.explain.run import explain as run_explain
    from sparq_replay.replay.runner import PoolRunner

    requested = parse_list(budgets, float, "--budgets") if budgets else None
    request = ExplainRequest(log, runs_root, results, frontier_dir, out, requested, seeds_or_count(seeds, n_seeds, 3),
                             scenarios, sweep, interventions, intervention_budget, online_counterparts, window,
                             grid_points, headroom_points, eval_episodes, replay, attempt_draws)
    opts, replay_log = guarded(lambda: plan_explain(request))
    if opts.intervention_seeds or opts.counterpart_seeds:
        err_console().print(online_cost(opts, replay_log), highlight=False)
    with (interruptible("finished cells are kept; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        report = guarded(lambda: run_explain(opts, replay_log, PoolRunner(pool), labelled(bar), pool))
    for f in report.findings:
        out_console().print(f"[bold]{f.title}[/bold]\n{f.sentence}\n", highlight=False)
    out_console().print("report: " + ", ".join(str(p) for p in report.paths.values()), highlight=False)


CeilingBudgetsOption = Annotated[str, typer.Option("--budgets", help="Budgets in %, comma-separated.")]
PopulationOption = Annotated[int, typer.Option("--population", help="Placements drawn per generation.")]
EliteOption = Annotated[int, typer.Option("--elite", help="Best placements each generation refits to.")]
GenerationsOption = Annotated[int, typer.Option("--generations", help="Generations of the search.")]
CheckSeedsOption = Annotated[int, typer.Option("--check-seeds", help="Fresh SAC seeds the winner is measured on "
                                               "again, paired with random.")]


@app.command()
def ceiling(log: LogOption = None, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS,
            budgets: CeilingBudgetsOption = "5,10", population: PopulationOption = 16, elite: EliteOption = 4,
            generations: GenerationsOption = 5, check_seeds: CheckSeedsOption = 5,
            eval_episodes: EvalEpisodesOption = DEFAULT_EVAL_EPISODES, out: OutOption = None, jobs: JobsOption = 0,
            ray: RayOption = None, ray_cpus: RayCpusOption = 1) -> None:
    """Search which steps should get the labels for the best held-out success (a measured, non-causal ceiling)."""
    from sparq_replay.explain.ceiling import CeilingSettings, plan_ceilings, search
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.report.tables import ceiling_tables

    if min(population, elite, generations, check_seeds, eval_episodes) < 1:
        fail("--population, --elite, --generations, --check-seeds and --eval-episodes must be >= 1")
    plans, replay_log = guarded(lambda: plan_ceilings(
        log, runs_root, results, out, parse_list(budgets, float, "--budgets"), check_seeds,
        CeilingSettings(population=population, elite=elite, generations=generations, eval_episodes=eval_episodes)))
    with (interruptible("finished cells are kept; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        found = [guarded(lambda p=plan, f=folder: search(p, replay_log, PoolRunner(pool), f, labelled(bar)))
                 for plan, folder in plans]
    print_tables(ceiling_tables(found), "table")
    out_console().print("results: " + ", ".join(f"{folder}/" for _, folder in plans), highlight=False)
