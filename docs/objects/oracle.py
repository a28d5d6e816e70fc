"""The objects task's scripted oracle, measured in physics (issue 53): how often does aiming at an object's centroid
pick it?

For each of the first N training episodes of seed 0 (each its own object, yaw and place, as collect draws them):
the oracle's answer executed from the episode's first state, and then again at every attempt until a success or
the episode's last attempt (the oracle's own episode). The same for the held-out set (eval seed, stream 1), and,
beside both, the cube's oracle on the cube's episodes. Writes ``docs/objects/oracle.json``.

    python docs/objects/oracle.py --episodes 300
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.sim.oracle import GroundTruth, ScriptedOracle
from sparq_replay.sim.tasks import make_env

HERE = Path(__file__).parent
Z = 1.959963984540054  # the normal's 97.5 % point


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of k successes in n independent tries."""
    p, z2 = k / n, Z * Z
    centre, half = (p + z2 / (2 * n)) / (1 + z2 / n), Z * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return float(centre - half), float(centre + half)


def measure(task: str, episodes: int, seed: int, stream: int) -> dict:
    env = make_env(EnvConfig(task=task), 0.7, seed=seed, stream=stream)
    oracle = ScriptedOracle()
    first, within, attempts, objects = [], [], [], []
    started = time.perf_counter()
    try:
        for k in range(episodes):
            env.reset(options={"episode": k})
            if hasattr(env, "object_id"):
                objects.append(env.object_id())
            n, done, info = 0, False, {}
            while not done:
                _, _, terminated, truncated, info = env.step(oracle.answer(GroundTruth(env.cube_xy())))
                n += 1
                if n == 1:
                    first.append(bool(info["success"]))
                done = terminated or truncated
            within.append(bool(info["success"]))
            attempts.append(n)
    finally:
        env.close()

    def rate(xs: list[bool]) -> dict:
        low, high = wilson_interval(int(sum(xs)), len(xs))
        return {"rate": float(np.mean(xs)), "low": low, "high": high, "n": len(xs)}
    return {"task": task, "seed": seed, "stream": stream, "episodes": episodes, "first_attempt": rate(first),
            "within_episode": rate(within), "mean_attempts": float(np.mean(attempts)),
            "distinct_objects": len(set(objects)), "seconds": time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    out = [measure("objects", args.episodes, 0, 0), measure("objects", min(args.episodes, 100), 10_000, 1),
           measure("cube", args.episodes, 0, 0)]
    for r in out:
        f, w = r["first_attempt"], r["within_episode"]
        print(f"{r['task']:8s} stream {r['stream']}: first attempt {f['rate']:.3f} [{f['low']:.3f}, {f['high']:.3f}], "
              f"within the episode {w['rate']:.3f} [{w['low']:.3f}, {w['high']:.3f}] over {r['episodes']} episodes "
              f"({r['distinct_objects']} objects), {r['seconds']:.0f} s")
    (HERE / "oracle.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
