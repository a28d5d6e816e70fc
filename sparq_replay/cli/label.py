"""The person-in-the-loop commands: ``label`` (a browser page), ``relabel`` (answers into a log), ``teacher``.

Registered on the main app; like every command here they parse, build library objects, call them
and format (the logic is in ``sparq_replay/label/``).
"""

from __future__ import annotations

import getpass
import json
from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import LogOption, RunsOption, err_console, fail, guarded, out_console


@app.command()
def label(
    log: LogOption = None,
    runs_root: RunsOption = Path("runs"),
    host: Annotated[str, typer.Option("--host", help="The address to bind (127.0.0.1: this machine only).")] =
    "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="The port (0: a free one).")] = 8765,
    every: Annotated[int, typer.Option("--every", help="Ask every k-th step.")] = 1,
    sample: Annotated[int, typer.Option("--sample", help="Ask a sample of N steps instead (with --seed).")] = 0,
    seed: Annotated[int, typer.Option("--seed", help="The sample's seed.")] = 0,
    who: Annotated[str | None, typer.Option("--who", help="Who answers (stored with each answer; default: the "
                                            "login name).")] = None,
    allow_host: Annotated[list[str] | None, typer.Option("--allow-host", help="Another name or address the page "
                          "is opened under (repeatable); with --host 0.0.0.0 this machine's own names count "
                          "already.")] = None,
) -> None:
    """Serve a page where a person answers the log's states (a click where the gripper should close)."""
    from sparq_replay.label.server import label_run
    from sparq_replay.replay.stream import default_log

    path = Path(log) if log is not None else guarded(lambda: default_log(runs_root))
    if port < 0 or port > 65535:
        fail(f"--port must be in 0..65535, got {port}")

    if host not in ("127.0.0.1", "localhost", "::1"):
        err_console().print(f"warning: --host {host} makes the page and its token reachable from other machines, "
                            "over plain HTTP (anyone who sees the URL can answer); it answers only under this "
                            "machine's names and --allow-host's", highlight=False, soft_wrap=True)

    def announce(url: str, question: dict) -> None:
        err_console().print(f"{question['answered']} of {question['asked']} asked steps answered; answers go to "
                            f"{path}/human/", highlight=False, soft_wrap=True)
        out_console().print(url, highlight=False, soft_wrap=True)

    guarded(lambda: label_run(path, host, port, announce, tuple(allow_host or ()), every=every, sample=sample,
                              seed=seed, who=who or getpass.getuser()))


@app.command()
def relabel(
    log: Annotated[Path, typer.Option("--log", help="The labelled dense log (a no_oracle run).")],
    out: Annotated[Path, typer.Option("--out", help="The new run folder (must not exist).")],
    answers: Annotated[Path | None, typer.Option("--answers", help="The run whose human/answers to use (default: "
                                                 "--log's).")] = None,
) -> None:
    """Write a dense log whose teacher branch is the person's answers, each simulated from its logged state."""
    from sparq_replay.label.relabel import relabel as run_relabel

    m = guarded(lambda: run_relabel(log, out, answers))
    s = m.source
    out_console().print(f"{out}: {m.steps_done} steps; the teacher answered {s['answered']} and abstained at "
                        f"{m.steps_done - s['answered']} (answers {s['answers_blake2b'][:12]}...)", highlight=False)


@app.command()
def teacher(
    log: Annotated[Path, typer.Argument(help="A relabelled log (sparq-replay relabel).")],
    out: Annotated[Path | None, typer.Option("--out", help="The teacher config (TOML) to write; default: "
                                             "<log>.teacher.toml beside the run.")] = None,
) -> None:
    """Measure the person against the scripted oracle on the same states, and write it as a teacher config."""
    from sparq_replay.label.teacher import measure_teacher, write_teacher_config

    target = out or Path(log).with_name(f"{Path(log).name}.teacher.toml")
    if target.exists():
        fail(f"{target} exists; choose another --out")
    measures = guarded(lambda: measure_teacher(log))
    guarded(lambda: write_teacher_config(measures, target, log))
    out_console().print(json.dumps(measures.to_dict(), indent=1), highlight=False, soft_wrap=True)
    err_console().print(f"teacher config: {target}", highlight=False)
