"""What the quick log's online runs say so far (``tests/data/quick-online-outcomes.parquet``): per pair (policy
minus random at a budget, paired by seed) and outcome (the final evaluation, or the mean of the last k), the
spread of the paired differences, any collapse, and the planner's forecast of the default group design with looks
at 10, 20, 30, 40 seeds from these numbers as a pilot.

    python docs/statistics/pilot.py      # writes docs/statistics/pilot.json and prints Markdown
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sparq_replay.online.frontier import OnlinePlan  # noqa: E402
from sparq_replay.online.planner import forecast  # noqa: E402
from sparq_replay.stats.group_sequential import GroupDesign, collapses  # noqa: E402
from sparq_replay.stats.intervals import t_interval  # noqa: E402

OUTCOMES = ("final", "last2", "last3", "last4")


def pairs(rows: list[dict], outcome: str) -> dict[tuple[str, float], np.ndarray]:
    value = {(r["policy"], r["budget_pct"], r["seed"]): r[f"{outcome}_success"] for r in rows}
    out = {}
    for policy in ("always", "sparq"):
        for budget in (5.0, 10.0):
            seeds = sorted(s for p, b, s in value if (p, b) == (policy, budget) and ("random", budget, s) in value)
            if seeds:
                out[(policy, budget)] = np.array([value[(policy, budget, s)] - value[("random", budget, s)]
                                                  for s in seeds])
    return out


def main() -> None:
    rows = pq.read_table(ROOT / "tests" / "data" / "quick-online-outcomes.parquet").to_pylist()
    plan = OnlinePlan(log="log", log_run_id="quick-no_oracle-s0", budgets=(5.0, 10.0),
                      policies=("random", "always", "sparq"), first_seed=1, max_seeds=40,
                      looks=(10, 20, 30, 40)).check()
    report = []
    for outcome in OUTCOMES:
        diffs = pairs(rows, outcome)
        if len(diffs) < 4:
            continue
        means = {k: float(d.mean()) for k, d in diffs.items()}
        sds = {k: float(d.std(ddof=1)) for k, d in diffs.items()}
        f = forecast(plan, means, sds, float(np.median([r["wall_seconds"] for r in rows])))
        report.append({"outcome": outcome, "pairs": [
            {"policy": p, "budget_pct": b, "seeds": len(d), "mean": means[(p, b)], "sd": sds[(p, b)],
             "t_interval": t_interval(list(d)), "collapses": len(collapses(list(d), threshold=5.0)),
             "forecast_decided": next(x["decided_share"] for x in f.pairs if (x["policy"], x["budget_pct"]) == (p, b)),
             "forecast_seeds": next(x["expected_seeds"] for x in f.pairs if (x["policy"], x["budget_pct"]) == (p, b))}
            for (p, b), d in sorted(diffs.items())], "expected_runs": f.expected_runs, "max_runs": f.max_runs,
            "seconds_per_run": f.seconds_per_run, "expected_core_hours": f.expected_core_hours})
    (Path(__file__).parent / "pilot.json").write_text(json.dumps(report, indent=1))
    z = GroupDesign((10, 20, 30, 40)).critical
    print(f"group design 10,20,30,40 (OBF): t critical values {', '.join(f'{c:.3f}' for c in z)}\n")
    print("| outcome | pair | seeds | mean | sd | fixed-n t 95 % (exploratory) | collapses | forecast: decided by 40 |"
          " expected seeds |\n|---|---|---|---|---|---|---|---|---|")
    for r in report:
        for p in r["pairs"]:
            lo, hi = p["t_interval"][1:]
            print(f"| {r['outcome']} | {p['policy']} − random @ {p['budget_pct']:g} % | {p['seeds']} | "
                  f"{p['mean']:+.3f} | {p['sd']:.3f} | [{lo:+.3f}, {hi:+.3f}] | {p['collapses']} | "
                  f"{100 * p['forecast_decided']:.0f} % | {p['forecast_seeds']:.1f} |")
        print(f"| {r['outcome']} | all four | | | | | | {r['expected_runs']:.0f} runs expected "
              f"({r['expected_core_hours']:.1f} core-hours at {r['seconds_per_run']:.0f} s a run) | of {r['max_runs']} |")


if __name__ == "__main__":
    main()
