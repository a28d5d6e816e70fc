"""The ``sparq-replay`` command line: typer commands that parse, build library objects, call them, format.

No logic lives here. Every expected failure (bad option, bad config, bad log) is a one-line ``error: ...`` on
stderr with exit code 2, never a traceback. One module per command group, all registered on ``app.app``:

* ``runs``: ``collect`` and ``runs``;
* ``frontier``: ``frontier`` (replayed or ``--online``) and ``validate``;
* ``explain``: ``explain`` and ``ceiling``;
* ``label``: ``label``, ``relabel`` and ``teacher``;
* ``data``: ``sql``, ``table``, ``plots`` and ``check``;
* ``tune``: ``tune``;
* ``model``: ``model`` (the chain replay's attempt model against physics);
* ``words``: the options, parsers, errors, consoles and progress bars they share (``bars``: the bars' columns).
"""

from sparq_replay.cli import runs, frontier, explain, label, data, tune, model  # noqa: F401  # isort: skip  (registers the commands in this order)
from sparq_replay.cli.app import app, main

__all__ = ["app", "main"]
