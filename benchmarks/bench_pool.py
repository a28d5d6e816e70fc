"""Benchmark (not a test): rounds of tasks on a local pool whose workers are kept between rounds, against a fresh
pool each round (what every round of an online frontier or a tuning study did before the pool kept its workers),
and a fresh pool each round of workers forked from the preloaded fork server (the default) against spawned ones
(before), measured side by side in one run.

Each task imports what an online run imports (the collector: torch, SB3, PyBullet), builds the cube task and an
optimizer, as the first things a worker does for a run; the tasks themselves are short, so the difference is the
workers' start.

    python benchmarks/bench_pool.py --rounds 4 --jobs 2
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from sparq_replay.cluster.pool import LocalPool


def task(i: int) -> int:
    import torch

    from sparq_replay.config import EnvConfig
    from sparq_replay.online.collect import collect_run  # noqa: F401  (what a run's worker imports)
    from sparq_replay.sim.env import PickCubeEnv

    env = PickCubeEnv(EnvConfig(), seed=i, cube_seed=i)
    env.reset(seed=i)
    env.close()
    torch.optim.Adam(torch.nn.Linear(2, 2).parameters())  # a learner's first optimizer: torch imports dynamo here
    return i


def rounds(pool_of_round, n_rounds: int, jobs: int) -> float:
    t0 = time.perf_counter()
    for r in range(n_rounds):
        pool = pool_of_round(r)
        pool.map(task, [(r * jobs + k,) for k in range(jobs)], lambda _i, _v: None)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    kept = LocalPool(args.jobs)
    fresh_pools: list[LocalPool] = []

    def fresh_of(start: str) -> Callable[[int], LocalPool]:
        def fresh(_r: int) -> LocalPool:
            for p in fresh_pools:
                p.close()
            fresh_pools.append(LocalPool(args.jobs, start=start))
            return fresh_pools[-1]

        return fresh

    t0 = time.perf_counter()  # the fork server's one start (it imports torch, SB3, PyBullet once)
    LocalPool(args.jobs).map(task, [(k,) for k in range(args.jobs)], lambda _i, _v: None)
    t_server = time.perf_counter() - t0
    t_fresh = rounds(fresh_of("forkserver"), args.rounds, args.jobs)
    t_spawned = rounds(fresh_of("spawn"), args.rounds, args.jobs)
    for p in fresh_pools:
        p.close()
    t_kept = rounds(lambda _r: kept, args.rounds, args.jobs)
    kept.close()
    print(f"{args.rounds} rounds of {args.jobs} tasks on {args.jobs} workers")
    print(f"  the fork server's first pool (once a driver): {t_server:6.1f} s")
    print(f"  a fresh pool each round, spawned workers:     {t_spawned:6.1f} s ({t_spawned / args.rounds:.1f} s a round)")
    print(f"  a fresh pool each round, forked workers:      {t_fresh:6.1f} s ({t_fresh / args.rounds:.1f} s a round)")
    print(f"  workers kept (forked):                        {t_kept:6.1f} s ({t_kept / args.rounds:.1f} s a round)")
    print(f"  ratio spawned / forked (fresh pools):         {t_spawned / t_fresh:6.2f}")
    print(f"  ratio fresh / kept (forked):                  {t_fresh / t_kept:6.2f}")


if __name__ == "__main__":
    main()
