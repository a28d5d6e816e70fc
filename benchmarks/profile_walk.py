"""Benchmark (not a test): where a lockstep walk's time goes, one replay mode after another (issue 52.4).

A walk of ``--cells`` SPARQ cells at 10 % (seeds 1..N) of a log, evaluated as the quick campaign evaluates (every
500 steps on 50 held-out cubes), profiled with cProfile in each mode in turn, one torch thread. Prints each mode's
walk time, its parts (training, the held-out evaluation and its attempts, the world's attempts, the proposals) and
the evaluation's attempt count: a chain cell's learner fails other held-out cubes than a logged cell's, and each
failed cube costs more attempts, so the evaluation is a cell's own outcome, not the mode's overhead.

    python benchmarks/profile_walk.py --log runs/quick-no_oracle-s0 [--cells 16] [--modes chain,logged]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from pathlib import Path

from _hotspots import print_hotspots

PARTS = ("train", "evaluate", "pick", "attempt_all", "propose", "results")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, required=True)
    parser.add_argument("--cells", type=int, default=16)
    parser.add_argument("--modes", default="chain,logged")
    args = parser.parse_args()

    import torch

    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.walk import walk_cells

    torch.set_num_threads(1)
    log = load_replay_log(args.log)
    points = max(1, log.steps // log.config.eval.every)
    for mode in args.modes.split(","):
        specs = [CellSpec("sparq", 10.0, 1 + k, str(args.log.resolve()), curve_points=points,
                          eval_episodes=log.config.eval.episodes, replay=mode) for k in range(args.cells)]
        profile = cProfile.Profile()
        start = time.perf_counter()
        profile.enable()
        walk_cells(specs, log)
        profile.disable()
        spent = time.perf_counter() - start
        stats = pstats.Stats(profile)
        picks = max((v[1] for k, v in stats.stats.items() if k[2] == "pick"), default=0)  # type: ignore[attr-defined]
        print(f"\n{mode}: a walk of {args.cells} cells, {log.steps} steps: {spent:.1f} s; "
              f"{picks} attempts in physics (the held-out evaluations')")
        print_hotspots(stats, PARTS, f"{mode}'s parts")


if __name__ == "__main__":
    main()
