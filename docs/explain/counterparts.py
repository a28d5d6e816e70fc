"""The online counterparts of docs/explain.md alone (without the rest of the explainer's report), resumable.

    python docs/explain/counterparts.py --log runs/quick-no_oracle-s0 --folder <results> --frontier <replay frontier>
        [--seeds 10] [--replay-seeds 10] [--budgets 5,10,20] [--link <folder with online/ runs to reuse> ...]

Runs ``explain/online_counterparts.py``'s design (the finding ``sparq-replay explain --online-counterparts`` writes):
the replay cells in ``--frontier`` (finished ones reused, missing ones added), the online runs under ``--folder``
after hard-linking the complete runs of every ``--link`` (an online frontier, the interventions' folder: runs of
the same policy, budget, seed and cubes are the same runs), and writes ``counterparts.json`` (the finding's
numbers and sentence) and ``counterparts.png`` beside this file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import vl_convert as vlc

from sparq_replay.cluster.pool import LocalPool
from sparq_replay.explain.online_counterparts import counterparts_finding, replay_groups, replay_side
from sparq_replay.online.runs import link_complete_runs
from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, read_record
from sparq_replay.replay.runner import LocalRunner
from sparq_replay.replay.stream import load_replay_log

HERE = Path(__file__).parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, required=True)
    ap.add_argument("--folder", type=Path, required=True)
    ap.add_argument("--frontier", type=Path, required=True, help="a replay frontier folder of the log")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--replay-seeds", type=int, default=10)
    ap.add_argument("--budgets", default="5,10,20")
    ap.add_argument("--link", type=Path, action="append", default=[])
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    for source in args.link:
        print(f"linked {link_complete_runs(source, args.folder)} complete runs from {source}", flush=True)
    log = load_replay_log(args.log)
    requested = tuple(float(b) for b in args.budgets.split(","))
    meta = read_record(args.frontier)
    stores = (FrontierStore(args.frontier, FrontierPlan(meta["log"], budgets, policies, tuple(range(args.replay_seeds)),
                                                        meta["curve_points"], meta["eval_episodes"],
                                                        meta["sparq_tuning"]), log, record=False)
              for policies, budgets in replay_groups(requested))
    replay = replay_side(stores, LocalRunner(args.jobs), lambda d, t: print(f"replay cells: {d}/{t}", flush=True))
    first = log.run.manifest.seed + 1
    finding = counterparts_finding(log, args.folder, requested, tuple(range(first, first + args.seeds)),
                                   replay, LocalPool(args.jobs),
                                   lambda label, d, t: print(f"{label}: {d}/{t}", flush=True))
    (HERE / "counterparts.json").write_text(json.dumps({"sentence": finding.sentence, **finding.numbers}, indent=1))
    (HERE / "counterparts.png").write_bytes(vlc.vegalite_to_png(finding.chart.to_dict(), scale=2))
    print(finding.sentence)


if __name__ == "__main__":
    main()
