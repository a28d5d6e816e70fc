"""`python -m sparq_replay` runs the CLI."""

from sparq_replay.cli import main

main()
