"""Fault injection at random moments (not a test; ``tests/test_faults.py`` is its fast variant at fixed points).

Collect the tiny campaign once uninterrupted (the reference), then again into another folder, killing it with
SIGKILL at N random moments -- each restart is a ``--resume`` -- and finally letting it finish. The resumed log
must equal the reference in every table (wall times aside) and pass ``sparq-replay check``. Then the same for a
small frontier, killed N times while it writes cells. Prints each kill's moment and the outcome.

    python benchmarks/fault_injection.py [--kills 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from sparq_replay.log.check import check_paths  # noqa: E402
from tests.conftest import TINY_TOML, rows_of  # noqa: E402
from tests.test_faults import tables_without_wall_time  # noqa: E402

CLI = [str(Path(sys.executable).with_name("sparq-replay"))]


def killed_run(cmd: list[str], after: float) -> str:
    """Start ``cmd``, SIGKILL it after ``after`` s; 'killed' or 'finished first'."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=after)
        return "finished first"
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return "killed"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        ref = [*CLI, "collect", "--config", str(TINY_TOML), "--runs", str(out / "ref")]
        t0 = time.perf_counter()
        subprocess.run(ref, check=True, capture_output=True)
        full = time.perf_counter() - t0
        cmd = [*CLI, "collect", "--config", str(TINY_TOML), "--runs", str(out / "faults"), "--resume"]
        outcomes = []
        for k in range(args.kills):
            after = rng.uniform(2.0, full)
            outcomes.append(killed_run(cmd, after))
            print(f"collect kill {k + 1}: after {after:5.2f} s -> {outcomes[-1]}", flush=True)
        subprocess.run(cmd, check=True, capture_output=True)
        same = tables_without_wall_time(out / "faults" / "tiny-random-s0") == tables_without_wall_time(
            out / "ref" / "tiny-random-s0")
        sound = check_paths([out / "faults"]).sound
        print(f"collect: {outcomes.count('killed')} kills landed of {args.kills}; resumed log equals the reference: "
              f"{same}; check sound: {sound}")
        log = out / "ref" / "tiny-random-s0"
        fargs = ["frontier", "--log", str(log), "--budgets", "10,20", "--policy", "random,sparq", "--n-seeds", "2",
                 "--curve-points", "1", "--eval-episodes", "2", "--jobs", "1"]
        t0 = time.perf_counter()
        subprocess.run([*CLI, *fargs, "--out", str(out / "fa")], check=True, capture_output=True)
        full = time.perf_counter() - t0
        outcomes = []
        for k in range(args.kills):
            after = rng.uniform(2.0, full)
            outcomes.append(killed_run([*CLI, *fargs, "--out", str(out / "fb")], after))
            print(f"frontier kill {k + 1}: after {after:5.2f} s -> {outcomes[-1]}", flush=True)
        subprocess.run([*CLI, *fargs, "--out", str(out / "fb")], check=True, capture_output=True)
        equal = all(rows_of(pq.read_table(out / "fa" / f"{n}.parquet").drop_columns(
            [c for c in ("wall_time",) if c in pq.read_table(out / "fa" / f"{n}.parquet").column_names]))
            == rows_of(pq.read_table(out / "fb" / f"{n}.parquet").drop_columns(
                [c for c in ("wall_time",) if c in pq.read_table(out / "fb" / f"{n}.parquet").column_names]))
            for n in ("frontier", "summary", "curves", "queries"))
        print(f"frontier: {outcomes.count('killed')} kills landed of {args.kills}; tables equal the uninterrupted "
              f"ones: {equal}; check sound: {check_paths([out / 'fb']).sound}")


if __name__ == "__main__":
    main()
