"""Benchmark (not a test): what checksum verification adds to loading a log for the replay.

Reads every table of the same complete run with every file verified against its manifest record, and with verification off
(the reader's ``verify`` replaced by a no-op), alternating, REPEATS times each, in one process; prints the
median of each and their ratio (the target: verification not noticeably slower, ratio close to 1).

    python benchmarks/bench_integrity.py --log runs/quick-no_oracle-s0 [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import sparq_replay.log.reader as reader
from sparq_replay.log.reader import open_run
from sparq_replay.log.schema import TABLES


def load(path: Path) -> int:
    """Every table of the run, as the replay and the views read them; returns the steps read."""
    run = open_run(path, require_complete=True)
    if not run.manifest.files:
        raise SystemExit(f"{path} has no checksum records (written before they existed): nothing to verify")
    tables = {t: run.read(t) for t in TABLES}
    return tables["steps"].num_rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--log", type=Path, required=True)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    real = reader.verify
    timings: dict[str, list[float]] = {"verified": [], "unverified": []}
    load(args.log)  # warm the page cache and the imports
    for _ in range(args.repeats):
        for mode in ("verified", "unverified"):
            reader.verify = real if mode == "verified" else (lambda path, record: None)
            t0 = time.perf_counter()
            steps = load(args.log)
            timings[mode].append(time.perf_counter() - t0)
    reader.verify = real
    size = sum(f.stat().st_size for f in Path(args.log).glob("*/*.parquet"))
    v, u = statistics.median(timings["verified"]), statistics.median(timings["unverified"])
    print(f"log {args.log}: {steps} steps, {size / 1e6:.2f} MB of Parquet")
    print(f"load with verification    {v * 1000:8.1f} ms (median of {args.repeats})")
    print(f"load without verification {u * 1000:8.1f} ms")
    print(f"ratio verified / unverified: {v / u:.3f}")


if __name__ == "__main__":
    main()
