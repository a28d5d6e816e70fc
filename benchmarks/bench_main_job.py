"""Benchmark (not a test): the README's main job on a fresh clone, timed command by command, with the machine's
speed measured beside it.

The README promises a first look in about five minutes. This machine's speed drifts by up to twofold within an
hour (a one-thread matrix product measured 67 and 130 GFLOP/s on one day), so a wall time alone says little: each
round clones the repository into a fresh folder, runs the README's first runnable block (the install, the collect,
the frontier) exactly as written, one command at a time, and measures a one-thread fp32 matrix product (the same
probe as ``bench_frontier.py``'s, under the library's own pinned numerics, since that is what the frontier's cells
run on) before the install, between the commands and after the last. The probe runs only between commands, so it
takes no time from them. Each round has an attempt cache of its own, empty as a newcomer's is (the chain front
fits its attempt model on 20,000 physics draws, once a machine).

    python benchmarks/bench_main_job.py [--rounds 2] [--out main-job.json] [--repo .]

Prints each round's time per command, the total, and the probe's GFLOP/s around each command; ``--out`` writes
the same as JSON. A round takes about five minutes and both cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARK = "<!-- runnable (tests/test_readme_commands.py) -->"
PROBE = """
import sparq_replay, time, torch
torch.set_num_threads(1)
a, w = torch.randn(8192, 64), torch.randn(64, 64)
torch.mm(a, w)
best = 0.0
for _ in range(5):
    t0 = time.perf_counter()
    for _ in range(100):
        torch.mm(a, w)
    best = max(best, 2 * 8192 * 64 * 64 * 100 / (time.perf_counter() - t0) / 1e9)
print(f"{best:.1f}")
"""


def main_job(readme: Path) -> list[str]:
    """The README's first runnable block, one shell command a line (what a newcomer types)."""
    lines = readme.read_text().splitlines()
    start = lines.index(MARK) + 2
    end = next(j for j in range(start, len(lines)) if lines[j].startswith("```"))
    return [line for line in lines[start:end] if line.strip() and not line.lstrip().startswith("#")]


def probe(python: str) -> float:
    """One-thread fp32 matmul GFLOP/s (best of 5), in a fresh process of ``python`` with the package imported."""
    out = subprocess.run([python, "-c", PROBE], capture_output=True, text=True, check=True, cwd=tempfile.gettempdir())
    return float(out.stdout.strip().splitlines()[-1])


def one_round(repo: Path, work: Path, probe_python: str) -> dict[str, object]:
    clone = work / "clone"
    started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True)
    commands = main_job(clone / "README.md")
    steps, speeds = [], [probe(probe_python)]
    # A newcomer's attempt cache is empty: the chain front's attempt model draws its physics once, in this round.
    env = {**{k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}, "SPARQ_CACHE": str(work / "cache")}
    for i, command in enumerate(commands):
        t0 = time.perf_counter()
        with open(work / f"command-{i}.log", "w") as out:
            done = subprocess.run(command, shell=True, cwd=clone, stdout=out, stderr=subprocess.STDOUT, env=env)
        if done.returncode != 0:
            tail = (work / f"command-{i}.log").read_text().splitlines()[-20:]
            raise SystemExit(f"`{command}` exited {done.returncode}; its last lines:\n" + "\n".join(tail))
        steps.append({"command": command, "seconds": round(time.perf_counter() - t0, 1)})
        speeds.append(probe(str(clone / ".venv/bin/python")))
    commit = subprocess.run(["git", "-C", str(clone), "rev-parse", "HEAD"], capture_output=True, text=True,
                            check=True).stdout.strip()
    return {"commit": commit, "started": started, "steps": steps,
            "total": round(sum(s["seconds"] for s in steps), 1), "gflops": speeds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--repo", type=Path, default=ROOT, help="the repository to clone (its committed HEAD)")
    parser.add_argument("--out", type=Path, default=None, help="write the rounds as JSON here")
    args = parser.parse_args()
    rounds = []
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="main-job-") as tmp:
            result = one_round(args.repo.resolve(), Path(tmp), sys.executable)
        rounds.append(result)
        print(f"round {r + 1}: total {result['total']:.0f} s; matmul probe (GFLOP/s, one thread) "
              + " -> ".join(f"{g:.0f}" for g in result["gflops"]))  # type: ignore[union-attr]
        for step in result["steps"]:  # type: ignore[union-attr]
            print(f"  {step['seconds']:7.1f} s  {step['command']}")
        if args.out:
            args.out.write_text(json.dumps({"rounds": rounds}, indent=1) + "\n")


if __name__ == "__main__":
    main()
