"""Benchmark (not a test): building the cube task's world with the UR5's visual meshes and without them (what
every env, replay cell, evaluator and online run does once), measured side by side in one run, alternating.

    python benchmarks/bench_env_start.py --repeats 10
"""

from __future__ import annotations

import argparse
import statistics
import time

from sparq_replay.sim.bullet import ASSETS, Simulator
from sparq_replay.sim.robot import UR5Gripper, merged_urdf_path
from sparq_replay.sim.task import CubeTask


def build(visuals: bool) -> float:
    start = time.perf_counter()
    sim = Simulator()
    sim.load_urdf("table", ASSETS / "table.urdf", fixed=True)
    UR5Gripper(sim, visuals=visuals)
    CubeTask(sim)
    elapsed = time.perf_counter() - start
    sim.close()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    merged_urdf_path(True), merged_urdf_path(False)  # both files written before anything is timed
    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(args.repeats):
        for visuals in (True, False):
            times[visuals].append(build(visuals))
    full, lean = statistics.median(times[True]), statistics.median(times[False])
    print(f"world with the arm's visual meshes: {full * 1000:.0f} ms (median of {args.repeats})")
    print(f"world without them (the default):   {lean * 1000:.0f} ms")
    print(f"ratio: {full / lean:.1f}x")


if __name__ == "__main__":
    main()
