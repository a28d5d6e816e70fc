"""The objects task's long-run check (docs/results/task-objects.md): the oracle's first-attempt success in blocks of
200 episodes of one env, every episode played to its end, and how many attempts went non-finite (after each the env
built its simulator anew). Before that mending, every block after episode 1,609 failed.

    python docs/objects/long_run.py --episodes 2400
"""

from __future__ import annotations

import argparse

import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.sim.task import to_normalised
from sparq_replay.sim.tasks import make_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2400)
    args = parser.parse_args()
    env = make_env(EnvConfig(task="objects"), 0.7, seed=0)
    first = []
    for k in range(args.episodes):
        env.reset(options={"episode": k})
        n, done = 0, False
        while not done:
            _, _, terminated, truncated, info = env.step(to_normalised(*env.cube_xy()))
            n += 1
            if n == 1:
                first.append(bool(info["success"]))
            done = terminated or truncated
    for i in range(0, len(first), 200):
        print(f"episodes {i}-{i + 199}: first-attempt success {np.mean(first[i:i + 200]):.3f}")
    print(f"attempts gone non-finite (the simulator built anew after each): {env.rebuilt}")


if __name__ == "__main__":
    main()
