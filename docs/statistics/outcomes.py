"""Every finished online run of an online frontier folder as one row: policy, budget, seed, the held-out success
of each evaluation, the final one and the means of the last 2, 3 and 4. The coverage tests resample these
(``tests/data/quick-online-outcomes.parquet``) and the outcome study reads them (docs/statistics.md).

    python docs/statistics/outcomes.py results/online-frontier-quick-no_oracle-s0 tests/data/quick-online-outcomes.parquet
"""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.log.reader import LogError, open_run


def outcomes(folder: Path) -> pa.Table:
    rows = []
    for manifest in sorted(Path(folder).glob("online/*/*/*/manifest.json")):
        try:
            run = open_run(manifest.parent, require_complete=True)
        except LogError:
            continue  # a run still going, or interrupted
        config = run.manifest.config
        evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
        success = [float(e["success_rate"]) for e in evals]
        wall = max(run.read("steps").column("wall_time").to_pylist())
        rows.append({"policy": run.manifest.policy, "budget_pct": float(config["query"]["budget_pct"]),
                     "seed": int(run.manifest.seed), "cubes": manifest.parents[2].name, "evals": success,
                     "final_success": success[-1], "wall_seconds": float(wall),
                     **{f"last{k}_success": sum(success[-k:]) / k for k in (2, 3, 4)}})
    return pa.Table.from_pylist(rows)


if __name__ == "__main__":
    table = outcomes(Path(sys.argv[1]))
    pq.write_table(table, sys.argv[2])
    print(f"{table.num_rows} runs -> {sys.argv[2]}")
