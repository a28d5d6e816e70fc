"""Benchmark (not a test): what a chain cell costs beside a ``logged`` cell, a ``chain-physics`` cell and the online
run it stands for, measured side by side in one process, one torch thread, the measures interleaved round by round.

On a no_oracle log of the quick campaign's settings (collected here at ``--steps``, evaluations as the quick
campaign: every 500 steps on 50 cubes, so held-out physics costs as it does in a frontier): one cell of
``--policy`` at 10 % in each mode, alone and as one of 16 cells walking in lockstep (the frontier's way: its time
is a sixteenth of the walk's), and one online run of the same policy, budget, seed and cubes (sparse, as
``frontier --online`` makes it). The attempt model's draws are read from the cache (``sparq-replay model`` fills
it). Prints each measure's median seconds and its ratio to the online run; ``--json`` writes them for
docs/chain/defaults_rule.py (``chain_over_online``: a chain cell in a 16-cell walk over an online run).

    python benchmarks/bench_chain.py [--rounds 2] [--steps 1000] [--policy sparq] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path


def _log(folder: Path, steps: int) -> tuple[Path, object]:
    from sparq_replay.config import load_campaign
    from sparq_replay.online.collect import collect_run

    config = dataclasses.replace(load_campaign("quick"), steps=steps)
    return folder / collect_run(folder, config, "no_oracle", 0).run_id, config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--policy", default="sparq")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    import torch

    from sparq_replay.config import cube_seed_of
    from sparq_replay.online.collect import collect_run
    from sparq_replay.online.runs import online_config
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.walk import walk_cells

    torch.set_num_threads(1)
    times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        log_dir, config = _log(Path(tmp), args.steps)
        log = load_replay_log(log_dir)
        points = max(1, args.steps // config.eval.every)

        def cells(mode: str, n: int) -> list[CellSpec]:
            return [CellSpec(args.policy, 10.0, 1 + k, str(log_dir), curve_points=points,
                             eval_episodes=config.eval.episodes, replay=mode) for k in range(n)]

        def online(r: int) -> None:
            run = online_config(config, config.steps, cube_seed_of(config, 0), 10.0, args.policy, 1)
            collect_run(Path(tmp) / f"online-{r}", run, args.policy, 1)

        for r in range(args.rounds):
            measures = {f"{mode} cell": (lambda mode=mode: walk_cells(cells(mode, 1), log))
                        for mode in ("logged", "chain", "chain-physics")}
            measures.update({f"{mode} cell in a walk of 16": (lambda mode=mode: walk_cells(cells(mode, 16), log))
                             for mode in ("logged", "chain")})
            measures["online run"] = lambda r=r: online(r)
            for name, fn in measures.items():
                start = time.perf_counter()
                fn()
                spent = time.perf_counter() - start
                times.setdefault(name, []).append(spent / 16 if "walk of 16" in name else spent)
                print(f"round {r + 1}: {name}: {times[name][-1]:.2f} s", flush=True)
    median = {name: statistics.median(v) for name, v in times.items()}
    online_s = median["online run"]
    print(f"\n{args.steps} steps, policy {args.policy} at 10 %, {args.rounds} rounds (median s, ratio to the online run):")
    for name, s in median.items():
        print(f"  {name:32s} {s:8.2f} s  {s / online_s:5.2f}x")
    over_logged = median["chain cell in a walk of 16"] / median["logged cell in a walk of 16"]
    print(f"a chain cell over a logged cell, both in a walk of 16: {over_logged:.2f}x")
    if args.json:
        args.json.write_text(json.dumps({"steps": args.steps, "policy": args.policy, "median_s": median,
                                         "chain_over_online": median["chain cell in a walk of 16"] / online_s,
                                         "chain_over_logged": over_logged}, indent=1))


if __name__ == "__main__":
    main()
