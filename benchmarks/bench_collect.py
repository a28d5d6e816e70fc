"""Benchmark (not a test): env attempts/s, and dense-logged collect vs plain SB3 ``SAC.learn`` on the same env.

Both trainings run in this one process, one after the other, at the same number of steps and the same SAC
settings, with one torch thread. The dense run's time is the wall time of its last logged step (its final
held-out evaluation is left out; periodic evaluations are switched off). Prints the ratios
dense / plain with the branch in this process and with the branch worker (target >= 0.85; the worker needs a
second free core), what two busy processes cost each other here (the bound on a second process's gain), and
where the in-process dense run's time goes.

    python benchmarks/bench_collect.py [--steps 1500]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import multiprocessing as mp
import pstats
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from _hotspots import print_hotspots
from stable_baselines3 import SAC

from sparq_replay.config import CampaignConfig, EvalConfig
from sparq_replay.learners.gated_sac import sac_kwargs
from sparq_replay.log.reader import open_run
from sparq_replay.online.collect import CollectOptions, collect_run
from sparq_replay.sim.env import PickCubeEnv


def env_rate(n: int = 200) -> float:
    env = PickCubeEnv(seed=0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2))
        if term or trunc:
            env.reset()
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def _timed_attempts(n: int, ready: Any, results: Any) -> None:
    """In a process of its own: n attempts (each a grasp of a fresh cube), started together with its siblings."""
    from sparq_replay.sim.task import to_normalised

    env = PickCubeEnv(seed=0)
    env.reset(seed=0)
    states = []
    for _ in range(n):
        env.reset()
        states.append((env.state(), to_normalised(*env.cube_xy())))
    ready.wait()
    t0 = time.perf_counter()
    for state, action in states:
        env.attempt_from(state, action)
    results.put((time.perf_counter() - t0) / n)


def contention(n: int = 150) -> tuple[float, float]:
    """Seconds per attempt with one busy process, and with two at once (the collector and its branch worker are
    two): both cores of this machine busy slow each process, which bounds what a second process can win."""
    ctx = mp.get_context("spawn")
    out = []
    for k in (1, 2):
        ready, results = ctx.Barrier(k), ctx.Queue()
        procs = [ctx.Process(target=_timed_attempts, args=(n, ready, results)) for _ in range(k)]
        for p in procs:
            p.start()
        times = [results.get() for _ in procs]
        for p in procs:
            p.join()
        out.append(float(np.mean(times)))
    return out[0], out[1]


def plain_rate(config: CampaignConfig) -> float:
    env = PickCubeEnv(config.env, gamma=config.learner.gamma, seed=0)
    model = SAC("MlpPolicy", env, seed=0, verbose=0, device="cpu", **sac_kwargs(config.learner))
    t0 = time.perf_counter()
    model.learn(config.steps)
    rate = config.steps / (time.perf_counter() - t0)
    env.close()
    return rate


def dense_rate(config: CampaignConfig, policy: str, profile: bool,
               branch_worker: bool = False) -> tuple[float, pstats.Stats | None]:
    with tempfile.TemporaryDirectory() as tmp:
        prof = cProfile.Profile() if profile else None
        if prof:
            prof.enable()
        manifest = collect_run(Path(tmp), config, policy, 0, CollectOptions(branch_worker=branch_worker))
        if prof:
            prof.disable()
        wall = open_run(Path(tmp) / manifest.run_id).read("steps").column("wall_time").to_pylist()[-1]
    return config.steps / wall, (pstats.Stats(prof) if prof else None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--policy", default="no_oracle")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = dataclasses.replace(CampaignConfig(), steps=args.steps, eval=EvalConfig(every=10**9, episodes=1))
    attempts = env_rate()
    plain = plain_rate(config)
    dense, _ = dense_rate(config, args.policy, profile=False)
    worker, _ = dense_rate(config, args.policy, profile=False, branch_worker=True)
    # The breakdown comes from a second, profiled run: cProfile's overhead must not touch the ratio.
    _, stats = dense_rate(dataclasses.replace(config, steps=min(500, args.steps)), args.policy, profile=True)
    print(f"env alone:                 {attempts:7.1f} pick attempts/s")
    print(f"plain SB3 SAC.learn:       {plain:7.1f} steps/s  ({args.steps} steps)")
    print(f"collect, dense logging:    {dense:7.1f} steps/s  ({args.steps} steps, policy {args.policy})")
    print(f"collect, branch worker:    {worker:7.1f} steps/s  (the counterfactual in a second process)")
    print(f"ratio dense / plain:       {dense / plain:7.3f}  (in-process branch)")
    print(f"ratio worker / plain:      {worker / plain:7.3f}  (target >= 0.85)")
    alone, together = contention()
    print(f"one attempt, 1 busy core:  {alone * 1000:7.2f} ms;  with 2 busy (as collector + worker): "
          f"{together * 1000:.2f} ms, x{together / alone:.2f}")
    print(f"so the worker design's ceiling, with no logging cost at all, is about {alone / together:.2f} of plain")
    if stats:
        names = ("_attempt", "branch", "train", "diagnostics", "flush", "checkpoint")
        print_hotspots(stats, names, "where the dense run's time goes")


if __name__ == "__main__":
    main()
