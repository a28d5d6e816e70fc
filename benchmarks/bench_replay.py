"""Benchmark (not a test): one replay cell against the online run it stands in for, at the same step count.

In one process, one after the other, with one torch thread: (1) collect a ``no_oracle`` log of N steps (the
base log, not timed against anything); (2) collect online with POLICY at budget B % for N steps, the run the
cell replaces; (3) replay the cell (POLICY, B %, seed 0) on the log. Periodic evaluations are off in both
and each ends with one held-out evaluation of the same size. Prints the ratio online / cell (goal >= 10)
and where the cell's time goes.

    python benchmarks/bench_replay.py [--steps 1500] [--policy random] [--budget 10]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pstats
import tempfile
import time
from pathlib import Path

import torch
from _hotspots import print_hotspots

from sparq_replay.config import CampaignConfig, EvalConfig, QueryConfig
from sparq_replay.online.collect import collect_run
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.walk import run_cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--policy", default="random")
    parser.add_argument("--budget", type=float, default=10.0)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--learner", default="batched", choices=["batched", "sb3"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    base = dataclasses.replace(CampaignConfig(), steps=args.steps,
                               eval=EvalConfig(every=10**9, episodes=args.eval_episodes))
    online_cfg = dataclasses.replace(base, name="online", query=QueryConfig(budget_pct=args.budget,
                                                                            random_p=args.budget / 100))
    with tempfile.TemporaryDirectory() as tmp:
        log_manifest = collect_run(Path(tmp), base, "no_oracle", 0)
        t0 = time.perf_counter()
        collect_run(Path(tmp), online_cfg, args.policy, 0)
        online = time.perf_counter() - t0
        log = load_replay_log(Path(tmp) / log_manifest.run_id)
        spec = CellSpec(args.policy, args.budget, 0, str(Path(tmp) / log_manifest.run_id), curve_points=1,
                        eval_episodes=args.eval_episodes)
        t0 = time.perf_counter()
        run_cell(spec, log, args.learner)
        cell = time.perf_counter() - t0
        prof = cProfile.Profile()  # a second, profiled run for the breakdown only
        prof.enable()
        run_cell(spec, log, args.learner)
        prof.disable()
    print(f"steps: {args.steps}, policy {args.policy}, budget {args.budget:g} %, learner {args.learner} (one cell)")
    print(f"online run (collect, dense logging):  {online:7.1f} s")
    print(f"replay cell (retrain + evaluate):     {cell:7.1f} s")
    print(f"ratio online / cell:                  {online / cell:7.2f}  (goal >= 10)")
    print_hotspots(pstats.Stats(prof), ("train", "diagnostics", "evaluate", "add", "decide"), "where the cell's time goes")

if __name__ == "__main__":
    main()
