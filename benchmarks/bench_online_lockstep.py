"""Benchmark (not a test): what online cells walked in lockstep with the batched learner could save, at most.

An online frontier's runs are separate ``collect`` runs (sparse logs: only the executed branch is simulated).
In lockstep, K runs would share one process and one batched SAC update, but each still needs its own physics,
gate and evaluations. So the most lockstep can save is the SB3 update minus the batched update's share:

    separate per run-step = t_step                       (measured: a real online run of the quick settings)
    lockstep per run-step >= t_step - t_train + t_batched(K) / K

Both sides are measured here in one run, one torch thread: an online run of ``--steps`` steps (its periodic
evaluations switched off, its final one left out: the wall time of its last logged step), the time its SB3
updates took inside it (``GatedSAC.train`` timed by a wrapper), and the batched update of K members on buffers of
the same size. Prints the bound on the speed-up for each K.

    python benchmarks/bench_online_lockstep.py [--steps 1500] [--k 6,16]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from sparq_replay.config import load_campaign
from sparq_replay.learners.batched import BatchedSAC
from sparq_replay.learners.gated_sac import GatedSAC
from sparq_replay.log.reader import open_run
from sparq_replay.online.collect import collect_run
from sparq_replay.online.runs import online_config
from sparq_replay.sim.env import PickCubeEnv

ROOT = Path(__file__).resolve().parents[1]


def online_step(steps: int, policy: str, budget: float) -> tuple[float, float, int]:
    """(seconds per step of a real online run, seconds of SB3 update per step inside it, gradient steps)."""
    base = load_campaign(ROOT / "campaigns" / "quick.toml")
    config = online_config(base, steps, -1, budget, policy, 1)
    config = dataclasses.replace(config, eval=dataclasses.replace(config.eval, every=10 * steps, episodes=1))
    spent, calls = [0.0], [0]
    real = GatedSAC.train

    def timed(self, gradient_steps: int, batch_size: int = 64) -> None:
        t0 = time.perf_counter()
        real(self, gradient_steps, batch_size)
        spent[0] += time.perf_counter() - t0
        calls[0] += gradient_steps

    GatedSAC.train = timed  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            manifest = collect_run(Path(tmp), config, policy, 1)
            wall = open_run(Path(tmp) / manifest.run_id).read("steps").column("wall_time").to_pylist()[-1]
    finally:
        GatedSAC.train = real  # type: ignore[method-assign]
    return wall / steps, spent[0] / steps, calls[0]


def batched_step(k: int, fill: int, reps: int = 60) -> float:
    """Seconds of one batched update of K members (quick settings' SAC, buffers of ``fill`` transitions)."""
    lc = load_campaign(ROOT / "campaigns" / "quick.toml").learner
    lc = dataclasses.replace(lc, learning_starts=0)
    env = PickCubeEnv(seed=0)
    b = BatchedSAC(lc, env.observation_space, env.action_space, list(range(k)), capacity=fill)
    rng = np.random.default_rng(0)
    members = np.arange(k)
    for _ in range(fill):
        b.add(members, rng.uniform(-1, 1, (k, 2)), rng.uniform(-1, 1, (k, 2)), rng.uniform(-1, 1, (k, 2)),
              rng.normal(size=k), rng.random(k) < 0.2, np.zeros(k, dtype=bool))
    b.train(3, lc.batch_size)
    t0 = time.perf_counter()
    b.train(reps, lc.batch_size)
    env.close()
    return (time.perf_counter() - t0) / reps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--k", default="6,16", help="grid sizes (online cells walked together)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ks = [int(k) for k in args.k.split(",")]
    print(f"online run, quick settings, {args.steps} steps (random at 10 %, sparse log, one thread):")
    t_step, t_train, grads = online_step(args.steps, "random", 10.0)
    per_grad = t_train / max(grads, 1) * args.steps
    print(f"  {t_step * 1e3:.2f} ms per step, of which SB3 updates {t_train * 1e3:.2f} ms "
          f"({100 * t_train / t_step:.0f} %; {per_grad * 1e3:.2f} ms per gradient step, {grads} of them)")
    print(f"{'K':>4} {'batched ms/update':>18} {'per member':>11} {'lockstep >= ms/run-step':>24} {'speed-up <=':>12}")
    for k in ks:
        t_b = batched_step(k, min(args.steps, 2000))
        share = t_b / k * grads / args.steps  # the batched update's share per run-step at the same update count
        bound = t_step - t_train + share
        print(f"{k:>4} {t_b * 1e3:>18.2f} {t_b / k * 1e3:>11.3f} {bound * 1e3:>24.2f} {t_step / bound:>12.2f}x")


if __name__ == "__main__":
    main()
