"""The rule for `tune`'s `--screen` and `--replay-seeds` defaults, applied to finished SPARQ studies on different logs.

The rule (docs/tuning.md, "The rule for the defaults", stated on 2026-12-17 before the second log's study had any
online result): the default stays `--screen replay` if Spearman's rho between replay and online scores has its
interval above 0 on every log, else it becomes `--screen none`; the default `--replay-seeds` becomes the smallest k
of `CANDIDATE_SEEDS` at which, in `replay_seeds.py`'s resampling, the online best is in the replay's top 4 in at least
`SHARE` of draws on every log, else it stays `CURRENT_SEEDS`. This script only reads: each study's
`tune-summary.json` and `docs/tuning/replay-seeds-<folder name>.json` (run `replay_seeds.py` on each folder first).

    python docs/tuning/defaults_rule.py /path/to/results/tune-quick /path/to/results/tune-s1
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

CANDIDATE_SEEDS = (3, 5)
SHARE = 0.95
CURRENT_SEEDS = 10
HERE = Path(__file__).resolve().parent


def decide(studies: list[tuple[str, dict, list[dict]]]) -> dict:
    """(name, tune-summary, replay-seeds rows) of each log's study -> the defaults the rule gives, with its reasons."""
    ranks = {name: (s["rho"], s["rho_low"], s["rho_high"], s["rho_points"]) for name, s, _ in studies}
    screen = "replay" if all(low > 0 for _, low, _, _ in ranks.values()) else "none"
    held = {k: {name: next(r["best_in_top4"] for r in rows if r["seeds"] == k) for name, _, rows in studies}
            for k in CANDIDATE_SEEDS}
    seeds = next((k for k in CANDIDATE_SEEDS if all(v >= SHARE for v in held[k].values())), CURRENT_SEEDS)
    return {"screen": screen, "replay_seeds": seeds, "rho": ranks, "best_in_top4": held}


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]]
    if len(folders) < 2 or not all((f / "tune-summary.json").exists() for f in folders):
        raise SystemExit("usage: python docs/tuning/defaults_rule.py <finished study folder> <another> ...")
    studies = []
    for f in folders:
        seeds_file = HERE / f"replay-seeds-{f.name}.json"
        if not seeds_file.exists():
            raise SystemExit(f"{seeds_file} is missing: run python docs/tuning/replay_seeds.py {f} first")
        studies.append((f.name, json.loads((f / "tune-summary.json").read_text()), json.loads(seeds_file.read_text())))
    got = decide(studies)
    for name, (rho, low, high, n) in got["rho"].items():
        print(f"{name}: rho {rho:+.2f} [{low:+.2f}, {high:+.2f}] over {n} candidates")
    for k, shares in got["best_in_top4"].items():
        print(f"{k} replay seeds: the online best in the replay's top 4 in "
              + ", ".join(f"{share:.0%} ({name})" for name, share in shares.items()))
    print(f"the rule gives: --screen {got['screen']} --replay-seeds {got['replay_seeds']}")


if __name__ == "__main__":
    main()
