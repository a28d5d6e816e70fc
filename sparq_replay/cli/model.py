"""``model``: the chain replay's attempt model fitted on physics draws and measured against physics."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sparq_replay.cli.app import app
from sparq_replay.cli.words import FormatOption, JobsOption, guarded, print_tables, task_pool


@app.command()
def model(
    config: Annotated[list[str] | None, typer.Option("--config", "-c", help="A campaign (TOML or shipped name; "
                                                     "repeatable). Default: every shipped campaign.")] = None,
    draws: Annotated[int, typer.Option("--draws", help="Physics draws the model is fitted on (cached).")] = 20_000,
    held_out: Annotated[int, typer.Option("--held-out", help="Physics draws of another seed it is measured on.")]
    = 3_000,
    logs: Annotated[list[Path] | None, typer.Option("--log", help="A dense log (repeatable): the model also measured "
                                                    "on its own attempts, the states a chain meets.")] = None,
    jobs: JobsOption = 0,
    fmt: FormatOption = "table",
) -> None:
    """Fit the attempt model of each campaign's physics on cached physics draws and print its accuracy."""
    from sparq_replay.attempts.measure import measure_campaigns
    from sparq_replay.config import load_campaign, shipped_campaigns
    from sparq_replay.replay.chain import model_on_log
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.report.attempts import model_tables

    names = config or list(shipped_campaigns())
    envs = guarded(lambda: {name: load_campaign(name).env for name in names})
    with task_pool(jobs, None, 1) as pool:
        measured = guarded(lambda: measure_campaigns(envs, draws, held_out, pool))
    on_logs = [(Path(p).name, branch, accuracy) for p in logs or ()
               for branch, accuracy in guarded(lambda p=p: model_on_log(load_replay_log(Path(p)), draws))]
    print_tables(model_tables(measured, on_logs), str(fmt))
