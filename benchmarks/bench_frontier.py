"""Benchmark (not a test): the batched learner against SB3, measured side by side in one run.

Parts (``--part``, default all that need no log):

* ``train``: the cost of one cell-step (one SAC gradient step of one member) at K = 1, 8, 16, 64, 256 against
  one SB3 gradient step on the same data, and the achieved GFLOP/s against a one-thread fp32 matmul.
* ``memory``: peak resident memory of a K = 64 batched learner sized for a 50,000-step log, and one SB3 model.
* ``grid`` (needs ``--log``): the same frontier grid with ``sb3`` and ``batched`` (wall times and their ratio,
  where a batched cell's time goes), and the distribution check: one cell over ``--check-seeds`` seeds with both
  learners (means, spread, and how many seeds' cells are identical).

    python benchmarks/bench_frontier.py --part train,memory
    python benchmarks/bench_frontier.py --part grid --log runs/quick-no_oracle-s0 --seeds 3 --jobs 2
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.logger import configure

from sparq_replay.config import EnvConfig, LearnerConfig
from sparq_replay.learners.batched import BatchedSAC
from sparq_replay.learners.gated_sac import GatedSAC, sac_kwargs
from sparq_replay.sim.env import PickCubeEnv

FILL = 2000  # transitions in every buffer before timing


def _flops_per_cell_step(config: LearnerConfig, obs: int = 2, act: int = 2) -> float:
    """Multiply-adds x 2 of one SAC gradient step at batch B: actor forward on obs and next obs, actor backward,
    target critics forward, critics forward and backward, critics forward and input-backward for the actor."""
    h = list(config.net_arch)
    actor = sum(a * b for a, b in zip([obs, *h], h, strict=False)) + 2 * h[-1] * act
    critic = 2 * (sum(a * b for a, b in zip([obs + act, *h], h, strict=False)) + h[-1])
    macs = config.batch_size * (2 * actor + 2 * actor + critic + 3 * critic + 2 * critic)
    return 2.0 * macs


def _fill(b: BatchedSAC, rng: np.random.Generator) -> None:
    k = np.arange(b.k)
    for _ in range(FILL):
        b.add(k, rng.uniform(-1, 1, (b.k, 2)), rng.uniform(-1, 1, (b.k, 2)), rng.uniform(-1, 1, (b.k, 2)),
              rng.normal(size=b.k), rng.random(b.k) < 0.2, np.zeros(b.k, dtype=bool))


def part_train(ks: list[int]) -> None:
    config = LearnerConfig(learning_starts=0)
    env = PickCubeEnv(EnvConfig(), gamma=config.gamma, seed=0)
    rng = np.random.default_rng(0)
    model = GatedSAC("MlpPolicy", env, seed=0, verbose=0, device="cpu", **sac_kwargs(config))
    model.set_logger(configure(None, []))
    for _ in range(FILL):
        model.replay_buffer.add(rng.uniform(-1, 1, (1, 2)), rng.uniform(-1, 1, (1, 2)), rng.uniform(-1, 1, (1, 2)),
                                rng.normal(size=1), np.array([False]), [{}])
    model.train(gradient_steps=10, batch_size=config.batch_size)
    t0 = time.perf_counter()
    model.train(gradient_steps=300, batch_size=config.batch_size)
    sb3 = (time.perf_counter() - t0) / 300
    a, w = torch.randn(8192, 64), torch.randn(64, 64)
    torch.mm(a, w)
    t0 = time.perf_counter()
    for _ in range(200):
        torch.mm(a, w)
    peak = 2 * 8192 * 64 * 64 * 200 / (time.perf_counter() - t0) / 1e9
    flops = _flops_per_cell_step(config)
    print(f"one SB3 SAC gradient step (64x64, batch 256, 1 thread): {sb3 * 1e3:.2f} ms")
    print(f"one-thread fp32 matmul (8192x64 @ 64x64): {peak:.0f} GFLOP/s; one cell-step is {flops / 1e6:.1f} MFLOP")
    print(f"{'K':>5} {'ms/step':>9} {'ms/cell-step':>13} {'x cheaper than SB3':>19} {'GFLOP/s':>8} {'% of matmul':>12}")
    for k in ks:
        b = BatchedSAC(config, env.observation_space, env.action_space, list(range(k)), capacity=FILL)
        _fill(b, rng)
        b.train(3, config.batch_size)
        n = max(5, 600 // k)
        t0 = time.perf_counter()
        b.train(n, config.batch_size)
        step = (time.perf_counter() - t0) / n
        gflops = flops * k / step / 1e9
        print(f"{k:>5} {step * 1e3:>9.2f} {step / k * 1e3:>13.3f} {sb3 / (step / k):>19.2f} {gflops:>8.1f} "
              f"{100 * gflops / peak:>11.0f}%")
    env.close()


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _memory_child(k: int, steps: int, sb3: bool) -> tuple[float, float]:
    """In a fresh process: (peak RSS before, after) building and training one learner for a ``steps``-step log."""
    torch.set_num_threads(1)
    config = LearnerConfig()
    space = spaces.Box(-1, 1, (2,), np.float32)
    before = _rss_mib()
    if sb3:
        env = PickCubeEnv(EnvConfig(), gamma=config.gamma, seed=0)
        before = _rss_mib()
        model = GatedSAC("MlpPolicy", env, seed=0, verbose=0, device="cpu", **sac_kwargs(config))
        model.set_logger(configure(None, []))
        for _ in range(FILL):
            model.replay_buffer.add(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1),
                                    np.array([False]), [{}])
        model.train(gradient_steps=5, batch_size=config.batch_size)
    else:
        b = BatchedSAC(config, space, space, list(range(k)), capacity=2 * steps)
        _fill(b, np.random.default_rng(0))
        b.train(5, config.batch_size)
    return before, _rss_mib()


def part_memory(k: int = 64, steps: int = 50_000) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        b0, b1 = pool.submit(_memory_child, k, steps, False).result()
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        s0, s1 = pool.submit(_memory_child, 1, steps, True).result()
    storage = 4 * 9 * min(LearnerConfig().buffer_size, 2 * steps) * k / 2**20
    print(f"peak RSS, K = {k} batched learner for a {steps:,}-step log: +{b1 - b0:.0f} MiB over the bare process "
          f"({b1:.0f} MiB in all; replay storage {storage:.0f} MiB); one SB3 SAC (100,000 buffer): +{s1 - s0:.0f} MiB")


def part_grid(log: Path, seeds: int, jobs: int, check_seeds: int, eval_episodes: int) -> None:
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_frontier
    from sparq_replay.replay.runner import LocalRunner
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.walk import run_cell, walk_cells

    replay_log = load_replay_log(log)
    first = replay_log.run.manifest.seed
    plan = FrontierPlan(str(log.resolve()), (5.0, 10.0, 20.0),
                        ("no_oracle", "random", "always", "sparq", "uncertainty", "hindsight"),
                        tuple(first + k for k in range(seeds)), eval_episodes=eval_episodes)
    times, tables = {}, {}
    for learner in ("batched", "sb3"):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            frontier, _ = run_frontier(FrontierStore(Path(tmp), plan, replay_log), LocalRunner(jobs, learner))
            times[learner] = time.perf_counter() - t0
            tables[learner] = frontier.drop_columns(["wall_time"]).sort_by([("policy", "ascending"),
                                                                            ("budget_pct", "ascending"),
                                                                            ("seed", "ascending")])
    print(f"grid: {len(plan.cells())} cells ({replay_log.steps} steps, {seeds} seeds), {jobs} processes")
    print(f"  sb3:     {times['sb3']:7.1f} s")
    print(f"  batched: {times['batched']:7.1f} s")
    print(f"  ratio sb3 / batched: {times['sb3'] / times['batched']:.2f}  (target >= 5)")
    print(f"  identical frontier tables: {tables['sb3'].equals(tables['batched'])}")
    # Where a batched walk's time goes: one chunk of every cell of one seed, profiled by phase.
    import cProfile
    import pstats

    from _hotspots import print_hotspots

    prof = cProfile.Profile()
    specs = [c for c in plan.cells() if c.seed == first]
    prof.enable()
    walk_cells(specs, replay_log, "batched")
    prof.disable()
    print_hotspots(pstats.Stats(prof), ("train", "evaluate", "diagnostics", "decide", "add"),
                   f"where a batched walk of {len(specs)} cells spends its time")
    # Distribution check: the same cell with both learners over check_seeds seeds.
    spec = CellSpec("random", 10.0, 0, str(log.resolve()), curve_points=1, eval_episodes=eval_episodes)
    specs = [dataclasses.replace(spec, seed=first + s) for s in range(check_seeds)]
    batched = [r.row["success_rate"] for r in walk_cells(specs, replay_log, "batched")[0]]
    sb3 = [run_cell(s, replay_log, "sb3")[0].row["success_rate"] for s in specs]
    print(f"distribution check, random at 10 %, {check_seeds} seeds:")
    print(f"  sb3     mean {statistics.mean(sb3):.3f}  sd {statistics.stdev(sb3):.3f}  {sb3}")
    print(f"  batched mean {statistics.mean(batched):.3f}  sd {statistics.stdev(batched):.3f}  {batched}")
    print(f"  seeds whose cells agree exactly: {sum(a == b for a, b in zip(sb3, batched, strict=True))}/{check_seeds}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="train,memory")
    parser.add_argument("--ks", default="1,8,16,64,256")
    parser.add_argument("--log", type=Path)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--check-seeds", type=int, default=8)
    parser.add_argument("--eval-episodes", type=int, default=50)
    args = parser.parse_args()
    torch.set_num_threads(1)
    parts = args.part.split(",")
    if "train" in parts:
        part_train([int(k) for k in args.ks.split(",")])
    if "memory" in parts:
        part_memory()
    if "grid" in parts:
        if args.log is None:
            parser.error("--part grid needs --log RUN_DIR")
        part_grid(args.log, args.seeds, args.jobs, args.check_seeds, args.eval_episodes)


if __name__ == "__main__":
    main()
