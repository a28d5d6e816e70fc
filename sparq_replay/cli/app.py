"""The typer application every command registers on, and the console-script entry point."""

from __future__ import annotations

import sys
import warnings
from typing import TextIO

import typer

from sparq_replay.cli.words import err_console, flush_notices

app = typer.Typer(help="Dense HiL-RL logs for SPARQ cube picking, replayable under any query policy and budget.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


def _version(value: bool) -> None:
    if value:
        import sparq_replay

        sys.stdout.write(f"sparq-replay {sparq_replay.__version__}\n")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", "-V", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Dense HiL-RL logs for SPARQ cube picking, replayable under any query policy and budget."""


@app.command("version")
def version_command() -> None:
    """Print the version."""
    _version(True)


def _one_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
              file: TextIO | None = None, line: str | None = None) -> None:
    """A warning as the tool's notices are: ``warning: ...`` on one line of standard error, without the source line
    Python would show (the library's warnings, e.g. numerics not pinned, speak to the user, not to a developer)."""
    err_console().print(f"warning: {message}", markup=False, highlight=False, soft_wrap=True)


def _report_bug() -> None:
    """The traceback of an error that is not the tool's own, and one line saying it is a bug and what to report."""
    import traceback

    import sparq_replay

    traceback.print_exc()
    err_console().print(f"bug: this is a bug in sparq-replay {sparq_replay.__version__}, not a problem with your input "
                        "or files; please report it with the traceback above and the command you ran",
                        markup=False, highlight=False, soft_wrap=True)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point. A usage error (unknown option or command, a value of the wrong type) is one
    line, ``error: ...``, and exit 2, like every other bad input; any other error is a bug: its traceback, a line
    saying so, and exit 1."""
    warnings.showwarning = _one_line
    try:
        code = app(argv, prog_name="sparq-replay", standalone_mode=False)
    except typer.TyperException as err:  # the parser's errors (click's, as typer ships them)
        if type(err).__name__ == "NoArgsIsHelpError":  # bare ``sparq-replay``: the help, as click would show it
            sys.stdout.write(err.format_message() + "\n")
            sys.exit(2)
        message = " ".join(err.format_message().split()).replace("Value error, ", "")
        err_console().print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Abort:
        sys.exit(130)
    except Exception:  # not the tool's own error (those are one line, exit 2, in cli/words.tool_errors): a bug
        _report_bug()
        sys.exit(1)
    code = code if isinstance(code, int) else 0
    if code == 0:
        flush_notices()
    sys.exit(code)
