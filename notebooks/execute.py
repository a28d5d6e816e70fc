"""Execute the notebooks in place with the installed code, so that they are committed with their outputs.

    python notebooks/execute.py --runs RUNS --results RESULTS [NAME ...]

Runs each notebook top to bottom in a fresh kernel (nbclient) with ``SPARQ_RUNS`` and ``SPARQ_RESULTS`` pointing at
the folders given (the main job's ``runs`` and ``results``), and writes it back with its outputs. A cell that
raises stops that notebook and leaves its file as it was. ``tests/test_db.py`` checks that the committed notebooks
hold the outputs of one such run, in order and without an error.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

HERE = Path(__file__).resolve().parent
NAMES = ("01_log_tour", "02_paper_table", "03_why_random")


def execute(name: str, runs: Path, results: Path) -> Path:
    """One notebook executed and written back; returns its path."""
    import nbformat
    from nbclient import NotebookClient

    path = HERE / f"{name}.ipynb"
    nb = nbformat.read(path, as_version=4)
    os.environ["SPARQ_RUNS"], os.environ["SPARQ_RESULTS"] = str(runs.resolve()), str(results.resolve())
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    nbformat.write(nb, path)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True)
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("names", nargs="*", default=list(NAMES))
    args = parser.parse_args()
    for name in args.names:
        print(execute(name, args.runs, args.results))


if __name__ == "__main__":
    main()
