"""The rule that decides whether the chain replay becomes the default replay, applied to finished measurements.

Stated on 2026-12-24 (docs/chain.md, "The rule for the defaults"), before any error-map point, study or benchmark
of the chain mode had a result. The chain becomes the default replay of `frontier`, `validate` and
`tune --screen replay` only if **all three** targets of issue 43 hold:

1. the error map in chain mode: at least `MAP_WITHIN` of the `MAP_POINTS` points (reward x base log x policy x
   budget, final held-out success, replay - online paired by seed) lie within +-`BAND`;
2. tune's SPARQ candidates on both logs: Spearman's rho between the chain's and the online scores >= `RHO`, and
   the regret of the chain's top-1 pick <= `REGRET`, on every log;
3. the cost: a chain cell at most `COST_SHARE` of an online run's core-seconds (`benchmarks/bench_chain.py`).

A target not yet measured counts as not met: the default stays `logged` until every one is measured and holds.
If the chain becomes the default, tune's screen default is decided again by docs/tuning/defaults_rule.py on the
chain's studies. This script only reads:

    python docs/chain/defaults_rule.py --map <error-map parquet> [--study <tune-summary.json> ...] [--cost <json>]

(the map: `docs/fidelity/error_map.py --replay chain` writes one; a study: `tune --screen replay --replay chain`;
the cost: `benchmarks/bench_chain.py --json`).

Decided again on 2026-12-25 (issue 49), on the same measurements, and kept here as the record. The rule above
bound two questions into one: is the chain's *front* faithful (targets 1 and 3: the error map and the cost), and
does it *rank tune's candidates* (target 2: rho over 16 SPARQ settings). They are separate decisions: the front of
``frontier``, ``validate`` and the explainer's causal replays rests on targets 1 and 3 alone; ``tune --screen
replay`` keeps target 2 as its own rule before it becomes a default. :func:`decide_split` applies both; on the
2026-12-24 measurements (42 of 54 points, cost 0.23, rho +0.83 and +0.66) it gives the chain as the front's
default and keeps tune's screen off. Evidence beyond the map (issue 49): on a fresh log of another seed with
SPARQ's tuned settings, against 20 online runs on the log's cubes, the chain's mean absolute error over four
points was 0.02 and the logged replay's 0.06; the logged replay put c10 - random at a 20 % budget at +0.01 where
online runs gave +0.11 and the chain +0.12. The second log's rho (+0.66) was short for the screen's seed noise
(split-half reliability 0.55), not for the model's bias (0.97 corrected for attenuation): a reason to measure the
screen again at more seeds, not to lower its bar. Measured again at 20 replay seeds (2026-12-25): rho +0.83 and
+0.65, top-1 regret 0.000 on both: the second log's rho did not rise, target 2 is missed again and tune's screen
stays off by default.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAP_POINTS = 54
MAP_WITHIN = 40
BAND = 0.05
RHO = 0.7
REGRET = 0.03
COST_SHARE = 0.25
LOGS = 2


def decide(map_errors: list[float] | None, studies: list[dict], cost_share: float | None) -> dict:
    """The defaults the rule gives, with each target's reading (None: not measured)."""
    within = None if map_errors is None else sum(abs(e) <= BAND for e in map_errors)
    targets = {
        "map": None if map_errors is None else (len(map_errors) == MAP_POINTS and within >= MAP_WITHIN),
        "rho": None if len(studies) < LOGS else all(s["rho"] >= RHO and s.get("regret_top1", 1.0) <= REGRET
                                                    for s in studies),
        "cost": None if cost_share is None else cost_share <= COST_SHARE,
    }
    default = "chain" if all(v is True for v in targets.values()) else "logged"
    return {"replay_default": default, "targets": targets, "within": within,
            "points": None if map_errors is None else len(map_errors),
            "rho": [(s.get("rho"), s.get("regret_top1")) for s in studies], "cost_share": cost_share}


def decide_split(map_errors: list[float] | None, studies: list[dict], cost_share: float | None) -> dict:
    """The 2026-12-25 decision: the front's default replay by the map and the cost; tune's screen by rho."""
    got = decide(map_errors, studies, cost_share)
    front = got["targets"]["map"] is True and got["targets"]["cost"] is True
    got["replay_default"] = "chain" if front else "logged"
    got["tune_screen_default"] = "replay" if front and got["targets"]["rho"] is True else "none"
    return got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", type=Path)
    parser.add_argument("--study", type=Path, action="append", default=[])
    parser.add_argument("--cost", type=Path)
    args = parser.parse_args()
    errors = None
    if args.map:
        import pyarrow.parquet as pq

        errors = [r["error"] for r in pq.read_table(args.map).to_pylist()]
    studies = [json.loads(p.read_text()) for p in args.study]
    cost = json.loads(args.cost.read_text())["chain_over_online"] if args.cost else None
    first = decide(errors, studies, cost)
    print(json.dumps(first, indent=1))
    print(f"the 2026-12-24 rule gives: the default replay {first['replay_default']!r}")
    split = decide_split(errors, studies, cost)
    print(f"the 2026-12-25 decision gives: the front's default replay {split['replay_default']!r}, tune's screen "
          f"{split['tune_screen_default']!r}")


if __name__ == "__main__":
    main()
