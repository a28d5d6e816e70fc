"""The command line's shared parts: consoles, the options several commands take (declared once, with their
choices), the one-line error rule, Ctrl-C, the pool of --jobs/--ray, the progress bars, and the notices of
deprecated spellings. The commands are in the modules beside it, one per command group.

One word, one meaning, in every command:

* ``--runs``: the folder of runs (one sub-folder per run), ``SPARQ_RUNS`` when not given;
* ``--results``: the folder of results folders, ``SPARQ_RESULTS`` when not given (the default home of every
  command's output folder);
* ``--out``: the one folder a command writes (a frontier's, a validation's, a report's, the figures');
* ``--frontier``: a frontier results folder a command reads;
* ``--seeds``: seeds, as a list or ranges (``0,1,2``, ``0-9``); ``--n-seeds N``: N seeds counted from a log's own;
* ``--force``: replace what is there; ``--resume``: continue it.
"""

from __future__ import annotations

import errno
import sys
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console

from sparq_replay.errors import SparqError, flag
from sparq_replay.querying.tuning import SparqTuning
from sparq_replay.report.tables import OutputFormat


def out_console() -> Console:
    """Standard output (made per call, so the terminal width is read when the command runs). Not a terminal
    (a pipe, a file), it is as wide as a table needs, so that no number is cut to fit 80 columns."""
    return Console() if sys.stdout.isatty() else Console(width=1000)


def err_console() -> Console:
    """Standard error: progress bars, errors and notices."""
    return Console(stderr=True)


# -- shared options -----------------------------------------------------------------------------------------
RunsOption = Annotated[Path, typer.Option("--runs", envvar="SPARQ_RUNS", show_envvar=True,
                                          help="The folder of runs (one sub-folder per run).")]
ResultsOption = Annotated[Path, typer.Option("--results", envvar="SPARQ_RESULTS", show_envvar=True,
                                             help="The folder of results folders (the default home of --out).")]
LogOption = Annotated[Path | None, typer.Option("--log", help="The log: a run folder (default: the newest complete "
                                               "no_oracle run under --runs).")]
CampaignLogOption = Annotated[str | None, typer.Option("--config", "-c", help="The log: the newest complete no_oracle "
                                                      "run of this campaign under --runs (a shipped name or a TOML "
                                                      "file; not with --log).")]
FrontierOption = Annotated[Path | None, typer.Option("--frontier", help="A frontier results folder to read.")]
SeedsOption = Annotated[str | None, typer.Option("--seeds", help="Seeds: a list or ranges, e.g. 0,1,2 or 0-9 "
                                                 "(a bare N still counts N seeds, deprecated: use --n-seeds).")]
JobsOption = Annotated[int, typer.Option("--jobs", "-j", help="Tasks in parallel, one process and torch thread each "
                                         "(0: one per core).")]
RayOption = Annotated[str | None, typer.Option("--ray", help="Run on a Ray cluster: 'local' (start one here), 'auto' "
                                               "(the one `ray start` runs here) or HOST:PORT; needs the ray extra "
                                               "(docs/scale.md).")]
RayCpusOption = Annotated[int, typer.Option("--ray-cpus-per-task", help="With --ray: cores (and torch threads) per "
                                            "task.")]
FormatOption = Annotated[OutputFormat, typer.Option("--format", "-f", help="table (terminal), markdown (e.g. for a "
                                                    "paper), csv or json (every number in full).")]
TuningOption = Annotated[SparqTuning, typer.Option("--sparq-tuning", help="SPARQ's cooldown at a budget b: 'rate' "
                                                   "(C = round(100/b) - 1, the paper's rule) or 'fixed' (the log's or "
                                                   "config's C).")]
ForceOption = Annotated[bool, typer.Option("--force", help="Replace what the output folder holds (of other "
                                           "settings too).")]
# -- the words several command groups share ----------------------------------------------------------------
RUNS, RESULTS = Path("runs"), Path("results")
BudgetsOption = Annotated[str, typer.Option("--budgets", help="Budgets in % of the log's steps, comma-separated, "
                                            "each in (0, 100].")]
NSeedsOption = Annotated[int | None, typer.Option("--n-seeds", help="N seeds counted from the log's own seed.")]
OutOption = Annotated[Path | None, typer.Option("--out", help="The folder this command writes (default: under "
                                                "--results, named after the log).")]
EvalEpisodesOption = Annotated[int, typer.Option("--eval-episodes", help="Held-out cubes per evaluation.")]
CampaignOption = Annotated[str | None, typer.Option("--campaign", help="The campaign whose runs to use, when the runs "
                                                    "folder holds several.")]

# Old spellings, kept for one release: each is hidden from --help and prints a notice when used.
OldOutRunsOption = Annotated[Path | None, typer.Option("--out", hidden=True, help="Deprecated: --runs.")]
OldFromFrontierOption = Annotated[Path | None, typer.Option("--from-frontier", hidden=True,
                                                            help="Deprecated: --frontier.")]


# -- errors, notices, Ctrl-C --------------------------------------------------------------------------------
def fail(message: str) -> NoReturn:
    """Print a one-line error and exit with code 2."""
    err_console().print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


_NOTICES: list[str] = []


def deprecated(old: str, new: str) -> None:
    """Note an old spelling; the notice is printed when the command has succeeded (an error stays one line)."""
    _NOTICES.append(f"note: {old} is deprecated and goes in the next release; use {new}")


def flush_notices() -> None:
    for notice in dict.fromkeys(_NOTICES):
        err_console().print(notice, markup=False, highlight=False, soft_wrap=True)
    _NOTICES.clear()


def renamed(new_value: Any, old_value: Any, old: str, new: str, default: Any = None) -> Any:
    """The value of an option given under its new or its old name (not both)."""
    if old_value is None:
        return new_value
    if new_value not in (None, default):
        fail(f"give {new} or {old}, not both")
    deprecated(old, new)
    return old_value


@contextmanager
def interruptible(message: str) -> Iterator[None]:
    """Ctrl-C inside: print ``interrupted: <message>`` and exit 130 (what is finished is kept by the library)."""
    try:
        yield
    except KeyboardInterrupt:
        err_console().print(f"interrupted: {message}", markup=False, highlight=False, soft_wrap=True)
        raise typer.Exit(130) from None


DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


@contextmanager
def tool_errors() -> Iterator[None]:
    """Inside, the tool's own errors (:class:`~sparq_replay.errors.SparqError`: a config, a log, a policy, a plan,
    a value given) and a full disk become :func:`fail`, one line naming the command line's flag for the setting
    at fault. Anything else, ``ValueError`` and ``KeyError`` too, is a bug and goes on to ``main``, which shows
    its traceback."""
    try:
        yield
    except SparqError as err:
        fail(err.worded(flag).splitlines()[0] if str(err) else type(err).__name__)
    except OSError as err:
        if err.errno not in DISK_FULL:
            raise
        fail(f"no space left writing {err.filename or 'a file'} ({err.strerror}); what was written before is "
             "kept and verified: free space and run the same command with --resume (collect) or again")


def given(ctx: typer.Context, names: tuple[str, ...]) -> list[str]:
    """The options among parameters ``names`` that the user gave (on the command line or by their environment
    variable), by their flag: what a command refuses where it would have no effect."""
    flags = {p.name: p.opts[0] for p in ctx.command.params}
    sources = {n: ctx.get_parameter_source(n) for n in names}  # typer's own click's enum: compared by name
    return [flags[n] for n, source in sources.items() if source is not None and source.name in ("COMMANDLINE",
                                                                                               "ENVIRONMENT", "PROMPT")]


def guarded(fn: Callable[[], Any]) -> Any:
    """``fn()`` under :func:`tool_errors`."""
    with tool_errors():
        return fn()


def log_of(log: Path | None, campaign: str | None, runs_root: Path) -> Path | None:
    """The log a command replays: ``--log``, or ``--config``'s newest complete no_oracle run under ``runs_root``
    (None: neither given, the command's own default)."""
    if campaign is None:
        return log
    if log is not None:
        fail("--log and --config both name the log: give one")
    from sparq_replay.config import load_campaign
    from sparq_replay.replay.stream import default_log

    return guarded(lambda: default_log(runs_root, load_campaign(campaign).name))


# -- parsing ------------------------------------------------------------------------------------------------
def parse_list(text: str, kind: type, what: str) -> tuple[Any, ...]:
    """Split a comma-separated option value, rejecting empty items, bad values and duplicates."""
    items = [t.strip() for t in text.split(",")]
    if any(not t for t in items):
        fail(f"{what}: empty item in {text!r}")
    try:
        values = tuple(kind(t) for t in items)
    except ValueError:
        fail(f"{what}: {text!r} is not a comma-separated list of {kind.__name__} values")
    if len(set(values)) != len(values):
        fail(f"{what}: duplicate values in {text!r}")
    return values


def parse_seeds(text: str, what: str = "--seeds") -> tuple[int, ...]:
    """Seeds as a list of numbers and ranges: '0,1,2', '0-9', '0-4,10'; each seed once, none negative."""
    seeds: list[int] = []
    for item in (t.strip() for t in text.split(",")):
        lo, sep, hi = item.partition("-")
        try:
            first, last = (int(lo), int(hi)) if sep else (int(item), int(item))
        except ValueError:
            fail(f"{what}: {item!r} in {text!r} is not a seed or a range a-b of seeds")
        if first < 0 or last < first:
            fail(f"{what}: {item!r} is not a range of seeds >= 0 (a-b with a <= b)")
        if last - first >= 100_000:
            fail(f"{what}: {item!r} is more than 100,000 seeds")
        seeds += range(first, last + 1)
    if len(set(seeds)) != len(seeds):
        fail(f"{what}: a seed appears twice in {text!r}")
    return tuple(seeds)


def seeds_or_count(seeds: str | None, n_seeds: int | None, default: int) -> tuple[int, ...] | int:
    """The seeds of --seeds, or a count (``--n-seeds``, a bare number in --seeds, or ``default``) that the plan
    counts from its log's own seed."""
    if seeds is not None and n_seeds is not None:
        fail("give --seeds or --n-seeds, not both")
    if n_seeds is not None:
        if n_seeds < 1:
            fail(f"--n-seeds must be >= 1, got {n_seeds}")
        return n_seeds
    if seeds is None:
        return default
    if seeds.strip().isdigit():
        deprecated(f"--seeds {seeds.strip()} as a count", f"--n-seeds {seeds.strip()} (or --seeds a-b for a range)")
        count = int(seeds)
        if count < 1:
            fail(f"--seeds must be >= 1 as a count, got {count}")
        return count
    return parse_seeds(seeds)


# -- pools and bars -----------------------------------------------------------------------------------------
@contextmanager
def task_pool(jobs: int, ray: str | None, cpus_per_task: int) -> Iterator[Any]:
    """The pool of --jobs or --ray, entered (a cluster that cannot be used is a one-line error)."""
    from sparq_replay.cluster.ray_pool import pool_for

    if cpus_per_task < 1:
        fail(f"--ray-cpus-per-task must be >= 1, got {cpus_per_task}")
    if jobs < 0:
        fail(f"--jobs must be >= 0 (0: one per core), got {jobs}")
    with ExitStack() as stack:
        yield guarded(lambda: stack.enter_context(pool_for(jobs, ray, cpus_per_task)))


def print_tables(tables: Any, fmt: str) -> None:
    """A :class:`~sparq_replay.report.tables.Tables` on stdout: rich for 'table', plain text otherwise."""
    if fmt == "table":
        out_console().print(tables.render(fmt))
    else:
        sys.stdout.write(tables.render(fmt))


def progress_bar(console: Console, label: str | None = None) -> Any:
    """The progress display of the grid commands, local or on Ray: a label (fixed, or each task's description), a
    bar, done/total, items per minute, the last finished item, the elapsed time."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from sparq_replay.cli.bars import PerMinuteColumn

    return Progress(TextColumn(label or "{task.description}"), BarColumn(), MofNCompleteColumn(), PerMinuteColumn(),
                    TextColumn("{task.fields[last]}"), TimeElapsedColumn(), console=console)


def run_bars(console: Console) -> Any:
    """The progress display of ``collect``: one bar per run, steps/s, success so far, queries used."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from sparq_replay.cli.bars import RateColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), RateColumn(),
                    TextColumn("success {task.fields[success]:.2f}"), TextColumn("queries {task.fields[queries]}"),
                    TimeElapsedColumn(), console=console, transient=False)


def labelled(bar: Any) -> Callable[[str, int, int], None]:
    """A progress callback (label, done, total) with one bar line per label, added when first seen."""
    tasks: dict[str, Any] = {}

    def progress(label: str, done: int, total: int) -> None:
        if label not in tasks:
            tasks[label] = bar.add_task(label, total=total, last="", start=done)
        bar.update(tasks[label], completed=done, total=total)

    return progress


def cell_progress(bar: Any, total: int) -> Callable[[int, int, Any], None]:
    """A frontier's progress callback (done, total, the cell just finished or None before the first)."""
    task = bar.add_task("cells", total=total, last="", start=0)

    def progress(done: int, _total: int, spec: Any) -> None:
        if spec is None:  # before the first cell: those a resumed frontier already has
            bar.update(task, completed=done, start=done)
        else:
            bar.update(task, completed=done, last=getattr(spec, "cell_id", ""))

    return progress


def say(text: str, fmt: str = "table") -> None:
    """A closing line (where results went): on stdout for the terminal format, on stderr when stdout carries a
    table in another format (so that a pipe gets the table alone)."""
    (out_console() if fmt == "table" else err_console()).print(text, highlight=False)
