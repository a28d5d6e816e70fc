"""The ``sparq-replay`` command line: typer commands that parse, build library objects, call them, format.

No logic lives here. Every expected failure (bad option, bad config, bad log) is a one-line ``error: ...`` on
stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from sparq_replay.config import CampaignConfig, ConfigError, load_campaign
from sparq_replay.log.manifest import ManifestError
from sparq_replay.log.reader import LogError
from sparq_replay.querying.registry import PolicyLoadError, resolve

app = typer.Typer(help="Dense HiL-RL logs for SPARQ cube picking, replayable under any query policy and budget.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


def out_console() -> Console:
    """Standard output (made per call, so the terminal width is read when the command runs)."""
    return Console()


def err_console() -> Console:
    """Standard error: progress bars and errors."""
    return Console(stderr=True)

EXPECTED_ERRORS: tuple[type[Exception], ...] = (ConfigError, LogError, ManifestError, PolicyLoadError, ValueError)

# -- shared options (defined once) ------------------------------------------------------------------------
OutOption = Annotated[Path, typer.Option("--out", help="Folder holding one sub-folder per run.")]


def fail(message: str) -> NoReturn:
    """Print a one-line error and exit with code 2."""
    err_console().print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def guarded(fn: Callable[[], Any]) -> Any:
    """Run ``fn``; turn the package's expected errors into :func:`fail`."""
    try:
        return fn()
    except EXPECTED_ERRORS as err:
        fail(str(err).splitlines()[0] if str(err) else type(err).__name__)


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


def build_campaign(config: Path | None, policy: str | None, steps: int | None, seeds: str | None,
                   budget: float | None) -> CampaignConfig:
    """The campaign from its TOML file (or the defaults) with the CLI's overrides applied and validated."""
    campaign = load_campaign(config) if config else CampaignConfig()
    changes: dict[str, Any] = {}
    if policy is not None:
        changes["policies"] = parse_list(policy, str, "--policy")
    if steps is not None:
        changes["steps"] = steps
    if seeds is not None:
        changes["seeds"] = parse_list(seeds, int, "--seeds")
    if budget is not None:
        changes["query"] = dataclasses.replace(campaign.query, budget_pct=budget)
    campaign = dataclasses.replace(campaign, **changes).validate()
    for name in campaign.policies:
        resolve(name)
    return campaign


@app.command()
def collect(
    config: Annotated[Path | None, typer.Option("--config", "-c", help="Campaign TOML (e.g. collect/quick.toml).")] = None,
    policy: Annotated[str | None, typer.Option("--policy", "-p", help="Query policies, comma-separated (registry "
                                               "names or module:Class).")] = None,
    steps: Annotated[int | None, typer.Option("--steps", "-n", help="Steps per run (overrides the config).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="One seed (shorthand for --seeds S).")] = None,
    seeds: Annotated[str | None, typer.Option("--seeds", help="Seeds, comma-separated: one run per policy and seed.")] = None,
    budget: Annotated[float | None, typer.Option("--budget", "-b", help="Hard query budget, % of steps, in [0, 100].")] = None,
    out: OutOption = Path("runs"),
    resume: Annotated[bool, typer.Option("--resume", help="Continue interrupted runs from their last checkpoint.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace existing run folders.")] = False,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="Runs in parallel (one process and torch thread each).")] = 1,
) -> None:
    """Train SAC with a query policy, consulting the oracle at every step, and log both branches to Parquet."""
    from sparq_replay.campaign import run_campaign

    if seed is not None and seeds is not None:
        fail("give --seed or --seeds, not both")
    if resume and force:
        fail("give --resume or --force, not both")
    if jobs < 1:
        fail(f"--jobs must be >= 1, got {jobs}")
    campaign = guarded(lambda: build_campaign(config, policy, steps, str(seed) if seed is not None else seeds, budget))
    try:
        manifests = guarded(lambda: run_campaign(campaign, out, resume=resume, force=force, jobs=jobs,
                                                 console=err_console()))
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


def main() -> None:
    """Console-script entry point."""
    app(prog_name="sparq-replay")
    sys.exit(0)
