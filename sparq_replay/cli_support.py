"""The command line's shared parts: consoles, the options several commands take, the one-line error rule, the
pool of --jobs/--ray, and the progress bars. ``cli.py`` holds the commands."""

from __future__ import annotations

import errno
import sys
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console

from sparq_replay.config import ConfigError
from sparq_replay.log.manifest import ManifestError
from sparq_replay.log.reader import LogError
from sparq_replay.querying.registry import PolicyLoadError
from sparq_replay.replay.frontier import FrontierError


def out_console() -> Console:
    """Standard output (made per call, so the terminal width is read when the command runs). Not a terminal
    (a pipe, a file), it is as wide as a table needs, so that no number is cut to fit 80 columns."""
    return Console() if sys.stdout.isatty() else Console(width=1000)


def err_console() -> Console:
    """Standard error: progress bars and errors."""
    return Console(stderr=True)

EXPECTED_ERRORS: tuple[type[Exception], ...] = (ConfigError, FrontierError, LogError, ManifestError, PolicyLoadError,
                                                ValueError)

# -- shared options (defined once) ------------------------------------------------------------------------
OutOption = Annotated[Path, typer.Option("--out", help="Folder holding one sub-folder per run.")]
LogOption = Annotated[Path | None, typer.Option("--log", help="The log: a run folder (default: the newest complete "
                                               "no_oracle run under --runs).")]
RunsRootOption = Annotated[Path, typer.Option("--runs", help="Where to look for the default log.")]
RayOption = Annotated[str | None, typer.Option("--ray", help="Run on a Ray cluster: 'local' (start one here), 'auto' "
                                               "(the one `ray start` runs here) or HOST:PORT; needs the ray extra "
                                               "(docs/scale.md).")]
RayCpusOption = Annotated[int, typer.Option("--ray-cpus-per-task", help="With --ray: cores (and torch threads) per "
                                            "task.")]
FormatOption = Annotated[str, typer.Option("--format", "-f", help="table (terminal), markdown (e.g. for a paper), "
                                           "csv or json (every number in full).")]


@contextmanager
def task_pool(jobs: int, ray: str | None, cpus_per_task: int) -> Iterator[Any]:
    """The pool of --jobs or --ray, entered (a cluster that cannot be used is a one-line error)."""
    from sparq_replay.cluster import pool_for

    if cpus_per_task < 1:
        fail(f"--ray-cpus-per-task must be >= 1, got {cpus_per_task}")
    with ExitStack() as stack:
        yield guarded(lambda: stack.enter_context(pool_for(jobs, ray, cpus_per_task)))


def check_format(fmt: str) -> None:
    from sparq_replay.tables import FORMATS

    if fmt not in FORMATS:
        fail(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")


def print_tables(tables: Any, fmt: str) -> None:
    """A :class:`~sparq_replay.tables.Tables` on stdout: rich for 'table', plain text otherwise."""
    if fmt == "table":
        out_console().print(tables.render(fmt))
    else:
        sys.stdout.write(tables.render(fmt))


def fail(message: str) -> NoReturn:
    """Print a one-line error and exit with code 2."""
    err_console().print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def guarded(fn: Callable[[], Any]) -> Any:
    """Run ``fn``; turn the package's expected errors, and a full disk, into :func:`fail`."""
    try:
        return fn()
    except EXPECTED_ERRORS as err:
        fail(str(err).splitlines()[0] if str(err) else type(err).__name__)
    except OSError as err:
        if err.errno not in DISK_FULL:
            raise
        fail(f"no space left writing {err.filename or 'a file'} ({err.strerror}); what was written before is "
             "kept and verified: free space and run the same command with --resume (collect) or again")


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


def progress_bar(console: Console, label: str | None = None) -> Any:
    """The progress display of frontier, explain and validate, local or on Ray: a label (fixed, or each task's
    description), a bar, done/total, items per minute, the last finished item, the elapsed time."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from sparq_replay.bars import PerMinuteColumn

    return Progress(TextColumn(label or "{task.description}"), BarColumn(), MofNCompleteColumn(), PerMinuteColumn(),
                    TextColumn("{task.fields[last]}"), TimeElapsedColumn(), console=console)


def labelled(bar: Any) -> Callable[[str, int, int], None]:
    """A progress callback (label, done, total) with one bar line per label, added when first seen."""
    tasks: dict[str, Any] = {}

    def progress(label: str, done: int, total: int) -> None:
        if label not in tasks:
            tasks[label] = bar.add_task(label, total=total, last="", start=done)
        bar.update(tasks[label], completed=done, total=total)

    return progress
