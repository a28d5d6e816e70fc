"""Benchmark (not a test): what the pinned numerics cost (``sparq_replay.numerics``: MKL_CBWR=COMPATIBLE, ATen AVX2),
side by side with the libraries' own code paths (``SPARQ_REPLAY_NUMERICS=native``), with MKL pinned alone, and with
the candidates for a faster reproducible path; and whether each setting makes the committed fingerprint (a faster
path may become the default only if it does).

Each measure runs in a fresh process per setting (MKL and ATen fix their path at their first use), the settings
interleaved round by round, one torch thread: (1) SB3 SAC gradient steps (64x64, batch 256) on a filled buffer;
(2) a lockstep walk of 16 batched replay cells on a no_oracle log; (3) a dense collect of the quick campaign's
settings. Prints each setting's median seconds and its ratio to native, then each setting's fingerprint.

    python benchmarks/bench_numerics.py [--rounds 3] [--steps 600] [--sac-steps 300]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SETTINGS = {
    "native": {"SPARQ_REPLAY_NUMERICS": "native"},
    "MKL pinned only": {"SPARQ_REPLAY_NUMERICS": "native", "MKL_CBWR": "COMPATIBLE"},
    "pinned (default)": {},
    # Candidates for a faster reproducible path (issue 52): MKL's AVX2 branch of its conditional numerical
    # reproducibility, and oneDNN capped at AVX2 beside the default pins.
    "MKL CBWR=AVX2": {"MKL_CBWR": "AVX2"},
    "pinned + oneDNN AVX2": {"ONEDNN_MAX_CPU_ISA": "AVX2"},
}
FINGERPRINT = Path(__file__).resolve().parents[1] / "tests" / "fingerprint.py"
MEASURES = ("sac", "cells", "collect")


def _config(steps: int):
    from sparq_replay.config import EvalConfig, load_campaign

    base = load_campaign("quick")
    return dataclasses.replace(base, steps=steps, eval=EvalConfig(every=10**9, episodes=10))


def worker(measure: str, log: str, steps: int, sac_steps: int) -> float:
    import torch

    import sparq_replay  # noqa: F401  (the pins, or not, before torch computes)

    torch.set_num_threads(1)
    if measure == "sac":
        import numpy as np
        from stable_baselines3 import SAC
        from stable_baselines3.common.logger import configure

        from sparq_replay.learners.gated_sac import sac_kwargs
        from sparq_replay.sim.env import PickCubeEnv

        cfg = _config(steps)
        model = SAC("MlpPolicy", PickCubeEnv(cfg.env, seed=0), seed=0, device="cpu",
                    **{**sac_kwargs(cfg.learner), "batch_size": 256})
        model.set_logger(configure(None, []))  # train() logs; learn() would have set one
        rng = np.random.default_rng(0)
        shape = model.observation_space.shape
        for _ in range(2000):
            model.replay_buffer.add(rng.normal(size=shape), rng.normal(size=shape), rng.uniform(-1, 1, (1, 2)),
                                    rng.normal(size=1), np.zeros(1), [{}])
        model.train(gradient_steps=10, batch_size=256)  # warm-up
        t0 = time.perf_counter()
        model.train(gradient_steps=sac_steps, batch_size=256)
        return time.perf_counter() - t0
    if measure == "cells":
        from sparq_replay.replay.cell import CellSpec
        from sparq_replay.replay.stream import load_replay_log
        from sparq_replay.replay.walk import walk_cells

        replay_log = load_replay_log(Path(log))
        specs = [CellSpec("random", 10.0, s, log, curve_points=1, eval_episodes=10) for s in range(16)]
        t0 = time.perf_counter()
        walk_cells(specs, replay_log)
        return time.perf_counter() - t0
    from sparq_replay.online.collect import collect_run

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        collect_run(Path(tmp), _config(steps), "random", 1)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--sac-steps", type=int, default=300)
    parser.add_argument("--worker", nargs=2, metavar=("MEASURE", "LOG"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker[0], args.worker[1], args.steps, args.sac_steps)))
        return
    base_env = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY",
                                                                  "SPARQ_REPLAY_NUMERICS")}
    with tempfile.TemporaryDirectory() as tmp:
        from sparq_replay.online.collect import collect_run

        log = str(Path(tmp) / collect_run(Path(tmp), _config(args.steps), "no_oracle", 0).run_id)
        times: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.rounds):
            for measure in MEASURES:
                for name, env in SETTINGS.items():
                    out = subprocess.run([sys.executable, __file__, "--steps", str(args.steps), "--sac-steps",
                                          str(args.sac_steps), "--worker", measure, log],
                                         env={**base_env, **env}, capture_output=True, text=True, check=True)
                    times.setdefault((measure, name), []).append(json.loads(out.stdout.strip().splitlines()[-1]))
    made = {name: _fingerprint({**base_env, **env}) for name, env in SETTINGS.items()}
    what = {"sac": f"SB3 SAC, {args.sac_steps} gradient steps (batch 256)",
            "cells": f"16 batched cells on a {args.steps}-step log", "collect": f"a dense collect, {args.steps} steps"}
    print(f"median of {args.rounds} rounds, one process per measure and setting, one torch thread")
    for measure in MEASURES:
        native = statistics.median(times[(measure, "native")])
        print(f"{what[measure]}:")
        for name in SETTINGS:
            t = statistics.median(times[(measure, name)])
            print(f"  {name:22s} {t:7.2f} s   {t / native:5.2f}x native")
    print("the committed fingerprint (tests/fingerprint.py), made under each setting:")
    for name, (same, branch) in made.items():
        print(f"  {name:22s} {'made' if same else 'NOT made':9s} (MKL ran its {branch} code path)")


def _fingerprint(env: dict[str, str]) -> tuple[bool, str]:
    """Whether a process with ``env`` makes the committed fingerprint, and the MKL code path it ran."""
    out = subprocess.run([sys.executable, str(FINGERPRINT)], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    committed = json.loads(FINGERPRINT.with_name("data").joinpath("fingerprint.json").read_text())
    return (got["log"], got["cell"]) == (committed["log"], committed["cell"]), str(got.get("mkl_branch"))


if __name__ == "__main__":
    main()
