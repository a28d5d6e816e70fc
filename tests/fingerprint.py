"""The committed fingerprint: digests of a tiny log and a tiny replay cell, so that any machine's CI says whether it
makes the committed numbers (``tests/test_numerics.py``).

The log is the short campaign's ``no_oracle`` run of seed 0 (``tests/data/short.toml``: 80 steps, learning from
step 40, two evaluations); the cell is ``random`` at 30 % of it, seed 1, two evaluations of two cubes. A digest is
BLAKE2b over the rows' ``repr`` (Python's float repr is exact and round-trips), the wall times left out.

    python tests/fingerprint.py            # this machine's digests, as JSON
    python tests/fingerprint.py --write    # ... written to tests/data/fingerprint.json (after a deliberate change)
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from datetime import date
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent
COMMITTED = HERE / "data" / "fingerprint.json"
#: The tiny cell: (policy, budget %, seed) and its evaluations (points, cubes each).
CELL = ("random", 30.0, 1)
CELL_EVALS = (2, 2)


def digest(value: object) -> str:
    return hashlib.blake2b(repr(value).encode(), digest_size=16).hexdigest()


def log_digest(run_dir: Path) -> str:
    """The log's steps (without their wall time), episodes and evaluations."""
    sys.path.insert(0, str(HERE))
    from conftest import tables_without_wall_time

    return digest(tables_without_wall_time(run_dir))


def cell_digest(run_dir: Path) -> str:
    """The tiny cell's frontier row (without its wall time), its chosen steps and its curve."""
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.walk import run_cell

    policy, budget, seed = CELL
    result, _ = run_cell(CellSpec(policy, budget, seed, str(run_dir), curve_points=CELL_EVALS[0],
                                  eval_episodes=CELL_EVALS[1]))
    row = {k: v for k, v in result.row.items() if k != "wall_time"}
    return digest((sorted(row.items()), result.queries, result.curve))


def make_log(out: Path) -> Path:
    """The tiny log, collected under ``out``."""
    sys.path.insert(0, str(HERE))
    from conftest import short_config

    from sparq_replay.online.collect import collect_run

    return out / collect_run(out, short_config(policies=("no_oracle",)), "no_oracle", 0).run_id


def fingerprint(run_dir: Path | None = None) -> dict[str, Any]:
    """This process's digests (of ``run_dir`` if given: it must be the tiny log) and the numerics they were made
    with."""
    from sparq_replay import numerics

    with tempfile.TemporaryDirectory() as tmp:
        log = run_dir or make_log(Path(tmp))
        found = {"log": log_digest(log), "cell": cell_digest(log)}
    here = numerics.here()
    return {**found, "numerics": numerics.numerics_label(here), "mkl_branch": here["mkl_branch"],
            "aten_capability": here["aten_capability"], "cpu": here["cpu"]}


def main() -> None:
    import sparq_replay  # noqa: F401  (the pins, before anything computes)

    found = fingerprint()
    if "--write" in sys.argv[1:]:
        COMMITTED.write_text(json.dumps({"log": found["log"], "cell": found["cell"], "made_on": found["cpu"],
                                         "numerics": found["numerics"], "date": date.today().isoformat()},
                                        indent=2) + "\n")
    print(json.dumps(found))


if __name__ == "__main__":
    main()
