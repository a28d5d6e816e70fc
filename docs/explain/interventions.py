"""The interventions of docs/explain.md alone (without the rest of the explainer's report), online and resumable.

    python docs/explain/interventions.py --log runs/quick-no_oracle-s0 --folder <results> [--seeds 10] [--budget 10]
        [--link <an online frontier or validate folder whose online/ runs to reuse>] [--name interventions]

Runs ``explain/interventions.py``'s arms (the same finding ``sparq-replay explain --interventions`` writes), links
the complete runs of ``--link`` first (hard links: random, always and SPARQ at the same budget, seeds and cubes
are the same runs), and writes ``<name>.json`` (the finding's numbers and sentence) and ``<name>.png`` beside
this file (``--name``: another log's interventions beside the quick log's).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import vl_convert as vlc

from sparq_replay.cluster.pool import LocalPool
from sparq_replay.explain.interventions import ARMS, interventions_finding
from sparq_replay.online.runs import link_complete_runs
from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_unfinished
from sparq_replay.replay.runner import LocalRunner
from sparq_replay.replay.stream import load_replay_log

HERE = Path(__file__).parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, required=True)
    ap.add_argument("--folder", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=float, default=10.0)
    ap.add_argument("--link", type=Path, default=None)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--name", default="interventions", help="the file names written beside this script")
    ap.add_argument("--replay-seeds", type=int, default=10, help="the arms' replay cells beside (0: none)")
    args = ap.parse_args()
    if args.link:
        print(f"linked {link_complete_runs(args.link, args.folder)} complete runs from {args.link}")
    log = load_replay_log(args.log)
    first = log.run.manifest.seed + 1
    report = lambda label, done, total: print(f"{label}: {done}/{total}", flush=True)  # noqa: E731
    cells = None
    if args.replay_seeds:
        plan = FrontierPlan(str(args.log.resolve()), (args.budget,), ARMS, tuple(range(args.replay_seeds)), 1)
        store = FrontierStore(args.folder / "replay", plan, log)
        run_unfinished(store, LocalRunner(args.jobs), lambda done, total, _s: report("replay cells", done, total))
        cells = store.load("frontier").to_pylist()
    finding = interventions_finding(log, args.folder, args.budget, tuple(range(first, first + args.seeds)),
                                    LocalPool(args.jobs), report, cells)
    numbers = {k: v for k, v in finding.numbers.items() if k != "curves"}
    (HERE / f"{args.name}.json").write_text(json.dumps({"sentence": finding.sentence, **numbers}, indent=1))
    (HERE / f"{args.name}.png").write_bytes(vlc.vegalite_to_png(finding.chart.to_dict(), scale=2))
    print(finding.sentence)


if __name__ == "__main__":
    main()
