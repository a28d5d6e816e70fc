"""``tune``: a query policy's settings searched on a log, screened by the replay, confirmed online."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import (
    RESULTS,
    RUNS,
    EvalEpisodesOption,
    ForceOption,
    FormatOption,
    JobsOption,
    LogOption,
    OutOption,
    RayCpusOption,
    RayOption,
    ResultsOption,
    RunsOption,
    TuningOption,
    err_console,
    guarded,
    interruptible,
    labelled,
    parse_list,
    print_tables,
    progress_bar,
    say,
    task_pool,
)
from sparq_replay.config import DEFAULT_EVAL_EPISODES
from sparq_replay.querying.tuning import SparqTuning
from sparq_replay.replay.terms import FrontierReplay
from sparq_replay.report.tables import OutputFormat

TunePolicyOption = Annotated[str, typer.Option("--policy", "-p", help="The policy whose settings to tune (a registry "
                                               "name or module:Class).")]
BudgetOption = Annotated[float, typer.Option("--budget", help="The budget in % of the log's steps, one for every "
                                             "candidate.")]
SpaceOption = Annotated[str, typer.Option("--space", help="The settings to search: 'patience=2:30, worsen_eps=0:0.2, "
                                          "cooldown=0:20, progress=return|dist' (low:high, low:high:log, a|b, or one "
                                          "value to fix).")]
CandidatesOption = Annotated[int, typer.Option("--candidates", help="Candidates Optuna proposes.")]
ReplaySeedsOption = Annotated[int, typer.Option("--replay-seeds", help="Replay cells a candidate (seeds from the "
                                                "log's own).")]
OnlineTopOption = Annotated[int, typer.Option("--online-top", help="Candidates confirmed online, the best replay "
                                              "scores first (0: every candidate).")]
OnlineSeedsOption = Annotated[int, typer.Option("--online-seeds", help="Online runs a confirmed candidate (seeds from "
                                                "the log's seed + 1).")]
SamplerOption = Annotated[str, typer.Option("--sampler", help="Optuna's sampler, seeded: 'qmc' (scrambled Sobol), "
                                            "'tpe' or 'random'.")]
SeedOption = Annotated[int, typer.Option("--seed", help="The sampler's seed.")]
TuneReplayOption = Annotated[FrontierReplay, typer.Option("--replay", help="With --screen replay: the screen's "
                                                         "replay mode ('chain': each cell its own episodes).")]
ScreenOption = Annotated[str, typer.Option("--screen", help="'none': the first --online-top candidates go online "
                                           "unscreened (the default: the replay ranked SPARQ's candidates on one log "
                                           "of two, docs/tuning.md); 'replay': candidates scored by replay cells "
                                           "first, the best go online.")]
TuneOutcomeOption = Annotated[str, typer.Option("--outcome", help="The online score: 'final' (the last held-out "
                                                "evaluation) or 'lastK' (the mean of the last K).")]
RungsOption = Annotated[str, typer.Option("--rungs", help="Where online runs pause for the pruner, as fractions of "
                                          "the run, comma-separated.")]
PrunerOption = Annotated[str, typer.Option("--pruner", help="'halving' (successive halving at the rungs), "
                                           "'prior' (the same quotas, one candidate at a time in the order of the "
                                           "replay calibrated online; with --screen replay) or 'none'.")]
ReductionOption = Annotated[int, typer.Option("--reduction", help="Successive halving keeps 1/R at each rung.")]
CheckPrunedOption = Annotated[int, typer.Option("--check-pruned", help="Pruned candidates run to the end anyway, to "
                                                "measure whether the pruner dropped a winner.")]
ReuseOption = Annotated[list[Path] | None, typer.Option("--reuse", help="A folder of online runs (an online "
                                                        "frontier's, validate's, another study's) whose complete runs "
                                                        "of the same settings are linked in, not run again.")]
PlanOption = Annotated[bool, typer.Option("--plan", help="Print what the study would run and stop.")]


@app.command()
def tune(space: SpaceOption, log: LogOption = None, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS,
         policy: TunePolicyOption = "sparq", budget_pct: BudgetOption = 10.0, candidates: CandidatesOption = 32,
         replay_seeds: ReplaySeedsOption = 10, online_top: OnlineTopOption = 4, online_seeds: OnlineSeedsOption = 6,
         sampler: SamplerOption = "qmc", seed: SeedOption = 0, screen: ScreenOption = "none",
         replay: TuneReplayOption = FrontierReplay.LOGGED,
         outcome: TuneOutcomeOption = "last4", rungs: RungsOption = "0.333,0.667", pruner: PrunerOption = "halving",
         reduction: ReductionOption = 2, check_pruned: CheckPrunedOption = 1,
         eval_episodes: EvalEpisodesOption = DEFAULT_EVAL_EPISODES,
         sparq_tuning: TuningOption = SparqTuning.RATE, reuse: ReuseOption = None, out: OutOption = None,
         jobs: JobsOption = 0, ray: RayOption = None, ray_cpus: RayCpusOption = 1, force: ForceOption = False,
         plan_only: PlanOption = False, fmt: FormatOption = OutputFormat.TABLE) -> None:
    """Tune a query policy's settings: online runs with successive halving decide; --screen replay screens first."""
    from sparq_replay.tune.measure import tune_study
    from sparq_replay.tune.page import write_page
    from sparq_replay.tune.plan import TuneSettings, default_folder, plan_tune
    from sparq_replay.tune.tables import cost_note, tune_tables

    plan, replay_log, parsed = guarded(lambda: plan_tune(
        log, runs_root, policy, budget_pct, space, TuneSettings(
            candidates=candidates, replay_seeds=replay_seeds, online_top=online_top, online_seeds=online_seeds,
            sampler=sampler, seed=seed, screen=screen, replay=str(replay), outcome=outcome,
            rungs=parse_list(rungs, float, "--rungs"), pruner=pruner, reduction=reduction, check_pruned=check_pruned,
            eval_episodes=eval_episodes, sparq_tuning=str(sparq_tuning))))
    folder = out or default_folder(plan.log_run_id, plan.policy, plan.budget_pct, results)
    err_console().print(cost_note(plan, replay_log, folder, tuple(reuse or ())), highlight=False, markup=False)
    if plan_only:
        return
    with (interruptible(f"finished cells and runs are kept in {folder}; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        found = guarded(lambda: tune_study(plan, replay_log, parsed, folder, pool, force, tuple(reuse or ()),
                                           labelled(bar)))
    paths = write_page(folder, found)
    print_tables(tune_tables(found), str(fmt))
    say(f"results: {folder}/ (candidates, online-runs .parquet, tune-summary.json, study.journal); report: "
        + ", ".join(str(p) for p in paths), str(fmt))
