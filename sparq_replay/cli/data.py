"""Reading what is there: ``sql`` (DuckDB over every log and result), ``table`` (the paper's Table 1), ``plots``
(the paper's Figure 2) and ``check`` (verify every run and results folder)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import (
    RESULTS,
    RUNS,
    CampaignOption,
    FormatOption,
    FrontierOption,
    OldFromFrontierOption,
    ResultsOption,
    RunsOption,
    fail,
    guarded,
    out_console,
    print_tables,
    renamed,
)
from sparq_replay.report.export import SqlFormat
from sparq_replay.report.tables import OutputFormat

QueryArgument = Annotated[str, typer.Argument(help="SQL over the views runs, steps, episodes, evals, frontier, summary, "
                                              "queries, curves.")]
SqlFormatOption = Annotated[SqlFormat, typer.Option("--format", "-f", help="table, csv, json or parquet.")]
OutputOption = Annotated[Path | None, typer.Option("--output", "-o", help="Write to this file (never overwritten).")]
PaperOption = Annotated[bool | None, typer.Option("--paper/--no-paper", help="The paper's published numbers beside "
                                                  "ours (default: when the terminal is wide enough).")]
FiguresOutOption = Annotated[Path | None, typer.Option("--out", help="Folder for figure2a/figure2b .html and .png "
                                                       "(default: plots under --results).")]
FiguresFrontierOption = Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder: also draw "
                                                            "each policy's online curve beside its replay cells' "
                                                            "(figure2a-replay).")]
PathsArgument = Annotated[list[Path] | None, typer.Argument(help="Runs, results folders, or folders holding them "
                                                            "(default: --runs and --results).")]


@app.command()
def sql(query: QueryArgument, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS,
        fmt: SqlFormatOption = SqlFormat.TABLE, output: OutputOption = None) -> None:
    """Run a DuckDB query with every view registered; print a table or write CSV, JSON or Parquet."""
    import duckdb

    from sparq_replay.db import connect, holds_data
    from sparq_replay.report.export import write_result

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
def paper_table_command(runs_root: RunsOption = RUNS, frontier: FrontierOption = None,
                        campaign: CampaignOption = None, paper: PaperOption = None,
                        fmt: FormatOption = OutputFormat.TABLE, old_from_frontier: OldFromFrontierOption = None) -> None:
    """The paper's Table 1 from online runs (mean and CI over seeds), beside the published numbers."""
    from sparq_replay.report.tables import frontier_table, online_table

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
def plots(runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS, out: FiguresOutOption = None,
          frontier: FiguresFrontierOption = None, campaign: CampaignOption = None) -> None:
    """Figure 2a (success vs timesteps) and 2b (queries per episode vs timesteps) from online runs."""
    from sparq_replay.report.charts import write_paper_figures
    from sparq_replay.report.cohorts import choose

    if not runs_root.is_dir():
        fail(f"no runs folder {runs_root} (give --runs or set SPARQ_RUNS)")
    if frontier is not None and not frontier.is_dir():
        fail(f"no frontier results folder {frontier}")
    cohort = guarded(lambda: choose(runs_root, campaign))
    paths = guarded(lambda: write_paper_figures(runs_root, out or results / "plots", frontier, cohort.run_ids))
    out_console().print(f"runs: {cohort.label}\nwrote " + ", ".join(str(p) for p in paths), highlight=False)


@app.command()
def check(paths: PathsArgument = None, runs_root: RunsOption = RUNS, results: ResultsOption = RESULTS) -> None:
    """Verify every run and results folder: checksums, sizes, row counts, step continuity, schema version."""
    from sparq_replay.attempts.draws import cache_root, check_cache
    from sparq_replay.log.check import check_paths

    targets = paths or [p for p in (runs_root, results) if p.exists()]
    if not targets:
        fail(f"nothing to check: no {runs_root}/ or {results}/ here; give a path")
    missing = [p for p in targets if not p.exists()]
    if missing:
        fail(f"{missing[0]} does not exist")
    report = check_paths(targets)
    cache = check_cache()
    for problem in [*report.problems, *cache.problems]:
        sys.stdout.write(f"problem: {problem}\n")
    for other in report.other_numerics:
        sys.stdout.write(f"numerics: {other}\n")
    sys.stdout.write(report.summary() + "\n")
    if cache.files:
        sys.stdout.write(f"attempt cache {cache_root()}: {cache.files} file(s), {len(cache.problems)} corrupt"
                         + (f", {len(cache.unrecorded)} without a checksum record (never read; drawn again when "
                            "needed)" if cache.unrecorded else "") + "\n")
    if not report.sound or cache.problems:
        raise typer.Exit(2)
    if report.runs + report.results == 0:
        fail(f"no runs or results folders in {', '.join(map(str, targets))}: nothing was checked")


RunArgument = Annotated[Path, typer.Argument(help="A dense log (a run folder).")]
MinariOption = Annotated[bool, typer.Option("--minari", help="As a Minari dataset (Arrow backend): the executed "
                                            "branch as episodes, the counterfactual branch and the gate in the infos.")]
DatasetsOption = Annotated[Path | None, typer.Option("--out", help="The Minari datasets folder to write into "
                                                     "(default: minari under --results).")]


@app.command()
def export(run: RunArgument, minari: MinariOption = False, out: DatasetsOption = None,
           results: ResultsOption = RESULTS) -> None:
    """Write a dense log in another field's format (--minari: a Minari offline-RL dataset)."""
    from sparq_replay.report.minari_export import export_minari

    if not minari:
        fail("give the format: --minari (the only one so far)")
    if not (run / "manifest.json").exists():
        fail(f"{run} is not a run folder (no manifest.json)")
    root = (out or results / "minari").resolve()
    target = guarded(lambda: export_minari(run, root))  # an existing dataset: ExportError, one line
    out_console().print(f"Minari dataset: {target} (load it with MINARI_DATASETS_PATH={root} and "
                        f"minari.load_dataset('{target.relative_to(root)}'))", highlight=False, soft_wrap=True)
