"""A finished tuning study's best candidate confirmed on new seeds.

The study chose its best candidate after looking at its online scores, so that candidate's difference with random
is the largest of several (the winner's curse) and its verdict is exploratory. This script states the test before
any run: the best candidate's settings (from the study's ``tune-summary.json``) at the seeds given, all past the
study's own, on the log's cubes, against random and the paper's settings at the same seeds (and against always,
the policy that spends its labels first), paired by seed; the study's outcome; one fixed-n t interval a
comparison, judged by ``stats.judge`` (margin 0.1). The runs go where the study would put them had it asked for
more seeds (``tune.confirm.runs_of``), so a later study reuses them; the references' runs come from the study's
folder (its ``--reuse`` linked the online frontier's) or are made.

    python docs/tuning/confirm.py /path/to/results/tune-quick --seeds 7-16 --jobs 2
        # writes docs/tuning/confirm-tune-quick.json and prints the verdicts
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sparq_replay.cluster.pool import LocalPool  # noqa: E402
from sparq_replay.log import lock  # noqa: E402
from sparq_replay.online.runs import run_online  # noqa: E402
from sparq_replay.replay.stream import load_replay_log  # noqa: E402
from sparq_replay.stats.intervals import judge, t_interval  # noqa: E402
from sparq_replay.tune.confirm import Arm, arm_value, references, runs_of  # noqa: E402
from sparq_replay.tune.plan import RECORD, TunePlan  # noqa: E402
from sparq_replay.tune.space import settings_of  # noqa: E402


def seed_range(text: str) -> list[int]:
    first, _, last = text.partition("-")
    return list(range(int(first), int(last or first) + 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path)
    parser.add_argument("--seeds", required=True, help="a range past the study's online seeds, e.g. 7-16")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    folder = args.study.resolve()
    asked = json.loads((folder / RECORD).read_text())
    fields = {f.name for f in dataclasses.fields(TunePlan)}
    plan = TunePlan(**{k: (tuple(v) if k == "rungs" else v) for k, v in asked.items() if k in fields})
    seeds = seed_range(args.seeds)
    studied = plan.online_seed_list()
    if min(seeds) <= max(studied):
        raise SystemExit(f"error: --seeds must be past the study's online seeds (up to {max(studied)})")
    summary = json.loads((folder / "tune-summary.json").read_text())
    best = summary["best"]
    settings = settings_of(json.loads(best["settings"]))
    log = load_replay_log(Path(plan.log))
    wide = dataclasses.replace(plan, online_seeds=max(seeds) - plan.log_seed)
    random, paper = references(plan)
    # always: the policy the interventions found spends its labels where they count (first attempts, early).
    always = Arm(-3, "always", ())
    arms = {"best": Arm(best["candidate"], plan.policy, settings), "random": random, "paper": paper,
            "always": always}
    runs = {name: [r for r in runs_of(wide, log, folder, arm) if r.seed in seeds] for name, arm in arms.items()}
    lock.acquire(lock.folder_lock(folder), f"tuning study folder {folder}")
    pool = LocalPool(args.jobs)
    try:
        run_online([r for rs in runs.values() for r in rs], pool,
                   lambda d, n, _r: print(f"online runs {d}/{n}", file=sys.stderr, flush=True))
    finally:
        pool.close()
    values = {name: arm_value(rs, plan.outcome)[1] for name, rs in runs.items()}
    out = {"study": folder.name, "candidate": best["candidate"], "settings": dict(settings), "seeds": seeds,
           "outcome": plan.outcome, "means": {n: sum(v.values()) / len(v) for n, v in values.items()},
           "per_seed": {n: {str(s): x for s, x in sorted(v.items())} for n, v in values.items()}, "comparisons": {}}
    for against in ("random", "paper", "always"):
        diffs = [values["best"][s] - values[against][s] for s in seeds]
        verdict = judge(*t_interval(diffs))
        out["comparisons"][against] = {"diff": verdict.mean, "low": verdict.low, "high": verdict.high,
                                       "verdict": verdict.kind, "seeds": len(diffs)}
        print(f"c{best['candidate']} - {against}: {verdict.mean:+.3f} [{verdict.low:+.3f}, {verdict.high:+.3f}], "
              f"{len(diffs)} new paired seeds: {verdict.kind}")
    Path(__file__).with_name(f"confirm-{folder.name}.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
