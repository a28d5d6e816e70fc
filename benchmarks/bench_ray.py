"""Benchmark (not a test): the same frontier cells on the local pool and on a local Ray cluster, 1 and 2 workers,
measured side by side in one run (cells per minute, ratios to one local worker), with a check that every
configuration gives the same cells.

    python benchmarks/bench_ray.py --log runs/quick-no_oracle-s0 --budgets 5,10 --seeds 2

Each configuration runs the whole grid from scratch; a Ray one includes the cluster's start (reported apart)
and the workers' first imports, which a long grid pays once.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from sparq_replay.cluster.pool import LocalPool
from sparq_replay.cluster.ray_pool import RayPool
from sparq_replay.replay.frontier import FrontierPlan
from sparq_replay.replay.runner import PoolRunner
from sparq_replay.replay.stream import load_replay_log


def _grid(pool: object, cells: list, learner: str) -> tuple[float, dict]:
    found: dict[str, dict] = {}
    t0 = time.perf_counter()
    PoolRunner(pool, learner).run(cells, lambda spec, result: found.__setitem__(spec.cell_id, result.row))  # type: ignore[arg-type]
    return time.perf_counter() - t0, {k: {c: v for c, v in r.items() if c != "wall_time"} for k, r in found.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--log", type=Path, required=True)
    ap.add_argument("--budgets", default="5,10")
    ap.add_argument("--policies", default="random,sparq")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--learner", default="batched")
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    log = load_replay_log(args.log)
    plan = FrontierPlan.for_log(args.log, log, tuple(float(b) for b in args.budgets.split(",")),
                                tuple(args.policies.split(",")), args.seeds, curve_points=1,
                                eval_episodes=args.eval_episodes)
    cells = plan.cells()
    print(f"{len(cells)} cells of {log.steps} steps ({args.learner} learner), {os.cpu_count()} cores")
    rows, reference = [], None
    for workers in (int(w) for w in args.workers.split(",")):
        seconds, found = _grid(LocalPool(workers), cells, args.learner)
        rows.append(("local", workers, seconds, 0.0, found))
        t0 = time.perf_counter()
        ray.init(num_cpus=workers, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
        start = time.perf_counter() - t0
        try:
            seconds, found = _grid(RayPool(), cells, args.learner)
        finally:
            ray.shutdown()
        rows.append(("ray", workers, seconds, start, found))
    reference = rows[0][4]
    base = rows[0][2]
    print("| runner | workers | grid (s) | cluster start (s) | cells/min | speed-up vs local 1 | same cells |")
    print("|---|---|---|---|---|---|---|")
    for runner, workers, seconds, start, found in rows:
        print(f"| {runner} | {workers} | {seconds:.1f} | {start:.1f} | {60 * len(cells) / seconds:.2f} | "
              f"{base / seconds:.2f} | {'yes' if found == reference else 'NO'} |")


if __name__ == "__main__":
    main()
