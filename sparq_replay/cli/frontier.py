"""``frontier`` (replayed cells, or ``--online`` runs judged against random) and ``validate`` (the replay measured
against online runs of the same policies, budgets and seeds)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import (
    RESULTS,
    RUNS,
    BudgetsOption,
    CampaignLogOption,
    EvalEpisodesOption,
    ForceOption,
    FormatOption,
    JobsOption,
    LogOption,
    NSeedsOption,
    OutOption,
    RayCpusOption,
    RayOption,
    ResultsOption,
    RunsOption,
    SeedsOption,
    TuningOption,
    cell_progress,
    deprecated,
    err_console,
    fail,
    given,
    guarded,
    interruptible,
    labelled,
    log_of,
    out_console,
    parse_list,
    print_tables,
    progress_bar,
    say,
    seeds_or_count,
    task_pool,
)
from sparq_replay.config import DEFAULT_EVAL_EPISODES
from sparq_replay.learners.base import LearnerKind
from sparq_replay.querying.tuning import SparqTuning
from sparq_replay.replay.terms import DEFAULT_ATTEMPT_DRAWS, DEFAULT_POLICIES, FrontierReplay, ReplayMode
from sparq_replay.report.tables import OutputFormat

if TYPE_CHECKING:
    from sparq_replay.online.frontier import OnlineSettings
    from sparq_replay.replay.frontier import CellOptions

CurvePointsOption = Annotated[int, typer.Option("--curve-points", help="Evaluations per cell (the last is final).")]
LearnerOption = Annotated[LearnerKind, typer.Option("--learner", help="'batched': every cell's SAC trained at once in "
                                                    "stacked tensors, bit-equal to SB3's; 'sb3': one "
                                                    "stable-baselines3 SAC per cell (the reference).")]
ReplayOption = Annotated[FrontierReplay, typer.Option("--replay", help="What an unqueried step executes: 'chain' "
                                                  "(each cell lives its own episodes, attempts' outcomes from the "
                                                  "attempt model: the faithful replay, docs/chain.md), 'logged' (the "
                                                  "log's learner branch: fast, biased; it replays the non-causal "
                                                  "policies too) or 'own' (each cell's own proposal, simulated again "
                                                  "from the logged state; docs/fidelity.md).")]
ValidationOption = Annotated[Path | None, typer.Option("--validation", help="A validate folder of this log whose "
                                                       "measured replay bias the outputs carry (default: its default "
                                                       "folder under --results, if it exists).")]
OnlineOption = Annotated[bool, typer.Option("--online", help="Every cell an online run of the log's config instead of "
                                            "a replay, seeds added in rounds until each policy's verdict against "
                                            "random is decided (anytime-valid intervals).")]
FirstSeedsOption = Annotated[int, typer.Option("--first-seeds", help="With --online: seeds every cell starts with.")]
RoundSeedsOption = Annotated[int, typer.Option("--round-seeds", help="With --online: seeds an undecided pair gets "
                                               "per round.")]
MaxSeedsOption = Annotated[int | None, typer.Option("--max-seeds", help="With --online: the most seeds a cell gets "
                                                   "(default 20, or the last of --looks).")]
LooksOption = Annotated[str | None, typer.Option("--looks", help="With --online --design group: the looks, seed counts "
                                                 "(e.g. 10,20,30,40), or K for K equal looks up to --max-seeds "
                                                 "(default 4).")]
SpendingOption = Annotated[str, typer.Option("--spending", help="With --design group: the alpha spending, 'obf' "
                                             "(O'Brien-Fleming type: little early) or 'pocock' (evenly).")]
OutcomeOption = Annotated[str, typer.Option("--outcome", help="With --online: what a verdict is judged on, 'final' "
                                            "(the last evaluation) or 'lastK' (the mean of the last K, e.g. last3).")]
PlanOption = Annotated[bool, typer.Option("--plan", help="With --online: print the design's forecast runs and "
                                          "core-hours, and run nothing.")]
ExpectSdOption = Annotated[float, typer.Option("--expect-sd", help="With --online: the spread of a paired difference "
                                               "the forecast assumes before any run (a pilot's replaces it).")]
CubesOption = Annotated[str, typer.Option("--cubes", help="With --online: the log's cubes ('log') or fresh ones.")]
ScreenOption = Annotated[Path | None, typer.Option("--screen", help="With --online: a replay frontier folder of the "
                                                   "same log; pairs it calls worse than random keep their first "
                                                   "seeds.")]
DesignOption = Annotated[str, typer.Option("--design", help="With --online: 'group' (planned looks, alpha spending, "
                                           "repeated intervals), 'fixed' (--max-seeds a cell, one round, t "
                                           "intervals) or 'anytime' (seeds in rounds, anytime-valid intervals).")]


FrontierPolicyOption = Annotated[str | None, typer.Option("--policy", "-p", help="Policies, comma-separated (registry "
                                                    "names or module:Class). Default: every registered policy the "
                                                    "replay can run (under `chain` the causal ones; the front says "
                                                    "which it left out).")]
AttemptDrawsOption = Annotated[int, typer.Option("--attempt-draws", help="With --replay chain: the physics draws "
                                                 "its attempt model is fitted on (drawn once per physics and "
                                                 "cached; docs/results/chain.md measures its accuracy by size).")]
#: Options only a replayed frontier reads, and options only ``--online`` reads: given with the other, refused.
REPLAY_ONLY = ("seeds", "n_seeds", "curve_points", "eval_episodes", "learner", "replay", "validation", "attempt_draws")
ONLINE_ONLY = ("first_seeds", "round_seeds", "max_seeds", "cubes", "screen", "design", "looks", "spending", "outcome",
               "plan", "expect_sd")


@app.command()
def frontier(ctx: typer.Context, budgets: BudgetsOption = "5,10,20", log: LogOption = None,
             config: CampaignLogOption = None, runs_root: RunsOption = RUNS,
             results: ResultsOption = RESULTS, policy: FrontierPolicyOption = None, seeds: SeedsOption = None,
             n_seeds: NSeedsOption = None, out: OutOption = None, jobs: JobsOption = 0, ray: RayOption = None,
             ray_cpus: RayCpusOption = 1, curve_points: CurvePointsOption = 4,
             eval_episodes: EvalEpisodesOption = DEFAULT_EVAL_EPISODES,
             sparq_tuning: TuningOption = SparqTuning.RATE, force: ForceOption = False,
             learner: LearnerOption = LearnerKind.BATCHED, replay: ReplayOption = FrontierReplay.CHAIN,
             fmt: FormatOption = OutputFormat.TABLE, validation: ValidationOption = None, online: OnlineOption = False,
             first_seeds: FirstSeedsOption = 3, round_seeds: RoundSeedsOption = 2, max_seeds: MaxSeedsOption = None,
             cubes: CubesOption = "log", screen: ScreenOption = None, design: DesignOption = "group",
             looks: LooksOption = None, spending: SpendingOption = "obf", outcome: OutcomeOption = "last4",
             plan: PlanOption = False, expect_sd: ExpectSdOption = 0.17,
             attempt_draws: AttemptDrawsOption = DEFAULT_ATTEMPT_DRAWS) -> None:
    """Replay a log under every policy and budget, retrain SAC per cell, and map the success-vs-budget front."""
    where, log = (jobs, ray, ray_cpus), log_of(log, config, runs_root)
    if ignored := given(ctx, REPLAY_ONLY if online else ONLINE_ONLY):
        fail(f"{', '.join(ignored)} {'is' if len(ignored) == 1 else 'are'} "
             + ("for a replayed frontier: --online runs every cell online" if online else "for --online only"))
    if online:
        from sparq_replay.online.frontier import OnlineSettings

        chosen_max, planned = _looks(looks, max_seeds, design)
        return _online_frontier(log, runs_root, results, budgets, policy, out, where, force, fmt, (plan, expect_sd),
                                OnlineSettings(first_seeds=first_seeds, round_seeds=round_seeds, max_seeds=chosen_max,
                                               cubes=cubes, sparq_tuning=str(sparq_tuning),
                                               screen=str(screen.resolve()) if screen else "",
                                               design=_design(design), looks=planned, spending=spending,
                                               outcome=outcome))
    chosen = seeds_or_count(seeds, n_seeds, 10)
    from sparq_replay.replay.frontier import CellOptions

    cells = CellOptions(curve_points, eval_episodes, str(sparq_tuning), ReplayMode(replay.value), attempt_draws)
    return _replay_frontier(log, runs_root, results, budgets, policy, chosen, out, where, force, fmt, validation,
                            str(learner), cells)


def _replay_frontier(log: Path | None, runs_root: Path, results: Path, budgets: str, policy: str | None,
                     chosen: tuple[int, ...] | int, out: Path | None, where: tuple[int, str | None, int], force: bool,
                     fmt: OutputFormat, validation: Path | None, learner: str, cells: CellOptions) -> None:
    """``frontier``: replayed cells, the chart, Table 1's blocks."""
    from sparq_replay.replay.cell import cached_log
    from sparq_replay.replay.chain import attempt_model_accuracy
    from sparq_replay.replay.frontier import FrontierRequest, plan_frontier, run_frontier
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.report.attempts import chain_model_note
    from sparq_replay.report.charts import frontier_chart, save_chart
    from sparq_replay.report.notes import labels_note, left_out_note
    from sparq_replay.report.tables import frontier_tables
    from sparq_replay.validate.bias import attach_to_frontier, validation_of

    store = guarded(lambda: plan_frontier(FrontierRequest(
        parse_list(budgets, float, "--budgets"), parse_list(policy, str, "--policy") if policy else None, chosen, log,
        runs_root, results, out, force, cells)))
    found = guarded(lambda: validation_of(store.log_run_id, validation, results))
    with (interruptible(f"finished cells are kept in {store.folder}; run the same command to resume"),
          task_pool(*where) as pool, progress_bar(err_console(), "frontier cells") as bar):
        progress = cell_progress(bar, len(store.plan.cells()))
        cell_rows, summary = guarded(lambda: run_frontier(store, PoolRunner(pool, learner), progress))
        model = (guarded(lambda: attempt_model_accuracy(cached_log(store.plan.log), store.plan.attempt_draws,
                                                        pool=pool)) if cells.replay is ReplayMode.CHAIN else None)
    if found is not None:
        summary = guarded(lambda: attach_to_frontier(store, summary, found))
    paths = save_chart(frontier_chart(summary), store.folder / "frontier")
    print_tables(frontier_tables(summary), fmt)
    if policy is None and (left := left_out_note(cells.replay)) is not None:
        say(left, str(fmt))
    if model is not None:
        say(chain_model_note(model), str(fmt))
    if (sources := labels_note(cell_rows)) is not None:
        say(sources, str(fmt))
    say(f"results: {store.folder}/ (frontier, summary, queries, curves .parquet); chart: "
        + ", ".join(str(p) for p in paths), str(fmt))


def _looks(looks: str | None, max_seeds: int | None, design: str) -> tuple[int, tuple[int, ...]]:
    """--max-seeds and --looks read together: (max seeds, the looks or () for the default four)."""
    from sparq_replay.online.frontier import default_looks
    from sparq_replay.stats.designs import Design

    if looks is None:
        return max_seeds or 20, ()
    if design != Design.GROUP:
        fail("--looks is for --design group")
    if looks.strip().isdigit():
        k = int(looks)
        if not 1 <= k <= 20:
            fail(f"--looks K must be 1..20 equal looks, got {k}")
        return max_seeds or 20, default_looks(max_seeds or 20, k)
    planned = parse_list(looks, int, "--looks")
    if max_seeds is not None and max_seeds != planned[-1]:
        fail(f"--max-seeds {max_seeds} is not the last of --looks ({planned[-1]})")
    return planned[-1], planned


def _design(design: str) -> str:
    """The design asked; 'sequential', the anytime design's name before 0.1, with a notice."""
    if design == "sequential":
        deprecated("--design sequential", "--design anytime")
        return "anytime"
    return design


def _online_frontier(log: Path | None, runs_root: Path, results: Path, budgets: str, policy: str | None,
                     out: Path | None,
                     where: tuple[int, str | None, int], force: bool, fmt: OutputFormat, planning: tuple[bool, float],
                     settings: OnlineSettings) -> None:
    """``frontier --online``: the forecast, then online cells look by look until decided."""
    from sparq_replay.online.frontier import default_folder, plan_online_frontier, run_online_frontier
    from sparq_replay.online.planner import follow_ups, plan_forecasts
    from sparq_replay.querying.registry import is_causal
    from sparq_replay.report.charts import frontier_chart, save_chart
    from sparq_replay.report.sources import Source
    from sparq_replay.report.tables import follow_up_note, online_frontier_tables, planner_tables

    names = (parse_list(policy, str, "--policy") if policy else
             tuple(p for p in DEFAULT_POLICIES if is_causal(p)))  # the replay's default set less what cannot run online
    plan, replay_log = guarded(lambda: plan_online_frontier(log, runs_root, parse_list(budgets, float, "--budgets"),
                                                            names, settings))
    folder = out or default_folder(plan.log_run_id, results)
    if plan.design.forecastable:
        forecasts = guarded(lambda: plan_forecasts(plan, folder, replay_log.wall_seconds, planning[1]))
        print_tables(planner_tables(plan, forecasts), str(fmt)) if planning[0] else err_console().print(
            planner_tables(plan, forecasts).note, highlight=False)
    if planning[0]:
        return
    with (interruptible(f"finished online runs are kept in {folder}; run the same command to resume"),
          task_pool(*where) as pool, progress_bar(err_console()) as bar):
        result = guarded(lambda: run_online_frontier(plan, replay_log, folder, pool, force, labelled(bar)))
    paths = save_chart(frontier_chart(result.summary, Source.of_design(result.design)), Path(folder) / "frontier")
    print_tables(online_frontier_tables(result, plan), str(fmt))
    say(follow_up_note(result.verdicts, follow_ups(result.verdicts)), str(fmt))
    say(f"results: {folder}/ (runs, summary, verdicts .parquet); chart: " + ", ".join(str(p) for p in paths), str(fmt))


ValidatePolicyOption = Annotated[str, typer.Option("--policy", "-p", help="Causal policies, comma-separated.")]
ValidateSeedsOption = Annotated[int | None, typer.Option("--n-seeds", help="N seeds a side, counted from the log's "
                                                         "seed + 1 (so that no fresh cube sequence is the log's).")]
ValidateCubesOption = Annotated[str, typer.Option("--cubes", help="Online runs on the log's cubes ('log': like with "
                                                  "like) and/or on fresh cubes ('fresh': what a user predicts).")]
ValidateReplayOption = Annotated[str, typer.Option("--replay", help="Replay modes: 'chain' (each cell its own "
                                                   "episodes on the attempt model: the frontier's default), 'logged' "
                                                   "(the log's trajectory, beside it as the control), "
                                                   "'own' (own proposals simulated again from the logged states), "
                                                   "'own-actions' (own proposals, logged progress statistics), "
                                                   "'chain-physics' (the chain in PyBullet: its reference).")]
LastKOption = Annotated[int, typer.Option("--last-k", help="The steadier outcome: mean over the last k evaluations.")]
FreshSeedsOption = Annotated[int, typer.Option("--fresh-seeds", help="Online runs on fresh cubes for the first N "
                                               "seeds only (0: all).")]
FreshBudgetsOption = Annotated[str | None, typer.Option("--fresh-budgets", help="Online runs on fresh cubes at these "
                                                        "budgets only (default: every budget).")]


@app.command()
def validate(log: LogOption = None, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS,
             budgets: BudgetsOption = "5,10", policy: ValidatePolicyOption = "random,always,sparq",
             seeds: SeedsOption = None, n_seeds: ValidateSeedsOption = None, cubes: ValidateCubesOption = "log,fresh",
             replay: ValidateReplayOption = "chain,logged", sparq_tuning: TuningOption = SparqTuning.RATE,
             last_k: LastKOption = 3, fresh_seeds: FreshSeedsOption = 0, fresh_budgets: FreshBudgetsOption = None,
             out: OutOption = None, jobs: JobsOption = 0, ray: RayOption = None, ray_cpus: RayCpusOption = 1,
             force: ForceOption = False, attempt_draws: AttemptDrawsOption = DEFAULT_ATTEMPT_DRAWS) -> None:
    """Measure the replay against online runs of the same policies, budgets and seeds; decompose its error."""
    from sparq_replay.replay.chain import attempt_model_accuracy
    from sparq_replay.replay.runner import PoolRunner
    from sparq_replay.report.attempts import chain_model_note
    from sparq_replay.report.tables import validation_tables
    from sparq_replay.validate.plan import ValidationSettings
    from sparq_replay.validate.run import plan_validation
    from sparq_replay.validate.run import validate as run_validate

    if last_k < 1 or fresh_seeds < 0:
        fail("--last-k must be >= 1, --fresh-seeds >= 0")
    chosen = seeds_or_count(seeds, n_seeds, 5)
    plan, replay_log, folder = guarded(lambda: plan_validation(
        log, runs_root, results, out, parse_list(policy, str, "--policy"), parse_list(budgets, float, "--budgets"),
        chosen, ValidationSettings(
            cubes=parse_list(cubes, str, "--cubes"), replays=parse_list(replay, str, "--replay"),
            sparq_tuning=str(sparq_tuning), last_k=last_k, fresh_seeds=fresh_seeds, attempt_draws=attempt_draws,
            fresh_budgets=parse_list(fresh_budgets, float, "--fresh-budgets") if fresh_budgets else ())))
    with (interruptible(f"finished cells and runs are kept in {folder}; run the same command to resume"),
          task_pool(jobs, ray, ray_cpus) as pool, progress_bar(err_console()) as bar):
        result = guarded(lambda: run_validate(plan, replay_log, folder, PoolRunner(pool), pool, labelled(bar), force))
        model = (guarded(lambda: attempt_model_accuracy(replay_log, plan.attempt_draws, pool=pool))
                 if ReplayMode.CHAIN in plan.replays
                 else None)
    print_tables(validation_tables(result.comparison, result.ranks), "table")
    if model is not None:
        out_console().print(chain_model_note(model), highlight=False)
    out_console().print("report: " + ", ".join(str(p) for p in result.paths.values()), highlight=False)
