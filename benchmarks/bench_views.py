"""Benchmark (not a test): the DuckDB views over many runs and over a million steps, without loading them.

Builds RUNS copies of one real run (rows re-keyed per copy; the values repeat) under a temp folder, then
times an aggregate over the ``steps`` view and reports the process's peak memory beside the data's size.

    python benchmarks/bench_views.py RUN_DIR [--runs 40] [--rows-per-run 25000]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay.db import connect


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--rows-per-run", type=int, default=25_000)
    args = parser.parse_args()
    base = pq.read_table(next((args.run_dir / "steps").glob("*.parquet")))
    reps = -(-args.rows_per_run // base.num_rows)
    big = pa.concat_tables([base] * reps).slice(0, args.rows_per_run)
    big = big.set_column(big.schema.get_field_index("step"), "step", pa.array(range(big.num_rows), pa.int64()))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for k in range(args.runs):
            run = root / f"copy-{k:03d}"
            (run / "steps").mkdir(parents=True)
            shutil.copy(args.run_dir / "manifest.json", run / "manifest.json")
            t = big.set_column(big.schema.get_field_index("run_id"), "run_id", pa.array([run.name] * big.num_rows))
            pq.write_table(t, run / "steps" / "part-0000.parquet", row_group_size=100_000)
        size = sum(p.stat().st_size for p in root.rglob("*.parquet"))
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        con = connect(root, root / "none")
        t0 = time.perf_counter()
        n, runs, _gain = con.execute("SELECT count(*), count(DISTINCT run_id), avg(oracle_reward - learner_reward) "
                                    "FROM steps").fetchone()
        agg = time.perf_counter() - t0
        t0 = time.perf_counter()
        per_run = con.execute("SELECT run_id, avg(queried::INT) FROM steps GROUP BY run_id").fetchall()
        grp = time.perf_counter() - t0
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    in_memory = big.nbytes * args.runs
    print(f"{runs} runs, {n:,} steps, {size / 2**20:.0f} MiB of Parquet ({in_memory / 2**20:.0f} MiB as Arrow in memory)")
    print(f"count + avg over the steps view: {agg:.2f} s; group by run: {grp:.2f} s ({len(per_run)} groups)")
    print(f"peak RSS before the queries {rss0 / 1024:.0f} MiB, after {rss1 / 1024:.0f} MiB "
          f"(grew {(rss1 - rss0) / 1024:.0f} MiB for {in_memory / 2**20:.0f} MiB of data)")
    assert n == args.runs * args.rows_per_run


if __name__ == "__main__":
    main()
