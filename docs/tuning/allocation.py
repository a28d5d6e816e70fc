"""Where a tuning study's candidates put their labels online, beside how they scored.

Per arm of a finished study (every candidate, random and the paper's settings): its online score (the study's
outcome, mean over its online seeds), the labels its runs used, their mean attempt index (0 = an episode's first
attempt) and their mean position in training (0 = the first step, 1 = the last), means over the same seeds, read
from the runs' own step logs (``explain.interventions.label_measures``, the interventions' measure). Then
Spearman's rho over the candidates between the online score and each placement measure, with its bootstrap
interval (``stats.correlation``). Exploratory: the candidates were drawn to search SPARQ's settings, not to test
where labels count (the interventions did that, docs/explain.md).

    python docs/tuning/allocation.py /path/to/results/tune-quick    # writes docs/tuning/allocation-tune-quick.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sparq_replay.explain.interventions import label_measures  # noqa: E402
from sparq_replay.querying.tuning import query_digest  # noqa: E402
from sparq_replay.stats.correlation import rank_correlation  # noqa: E402
from sparq_replay.tune.confirm import outcome_of  # noqa: E402

MEASURES = ("labels", "label_attempt", "label_position")


def arm_folder(row: dict) -> str:
    settings = json.loads(row["settings"])
    return f"q{query_digest(settings)}" if settings else "log"


def arm_policy(row: dict, policy: str) -> str:
    return "random" if row["candidate"] == -1 else policy


def measure(folder: Path) -> dict:
    plan = json.loads((folder / "tune.json").read_text())
    seeds = range(plan["log_seed"] + 1, plan["log_seed"] + 1 + plan["online_seeds"])
    rows = []
    for row in pq.read_table(folder / "candidates.parquet").to_pylist():
        policy = arm_policy(row, plan["policy"])
        where = folder / "online" / arm_folder(row) / f"b{plan['budget_pct']:g}"
        runs = []
        for seed in seeds:
            found = [d for d in where.glob(f"*-{policy}-s{seed}") if d.is_dir()]
            if len(found) != 1:
                raise SystemExit(f"error: {row['label']} seed {seed}: no single complete run under {where}")
            m = label_measures(found[0], policy, seed)
            m["outcome"] = outcome_of([{"step": s, "success_rate": v} for s, v in m["evals"]], plan["outcome"])
            runs.append(m)
        rows.append({"candidate": row["candidate"], "label": row["label"], "settings": json.loads(row["settings"]),
                     "replay": row["replay"], "online": float(np.mean([m["outcome"] for m in runs])),
                     "seeds": len(runs), **{k: float(np.mean([m[k] for m in runs])) for k in MEASURES}})
    cands = [r for r in rows if r["candidate"] >= 0]
    rho = {}
    for k in MEASURES:
        c = rank_correlation([r[k] for r in cands], [r["online"] for r in cands])
        rho[k] = {"rho": c.rho, "low": c.low, "high": c.high, "points": c.points}
    return {"study": folder.name, "outcome": plan["outcome"], "rows": rows, "rho_with_online": rho}


def markdown(found: dict) -> str:
    lines = ["| arm | online | labels | mean attempt of a label | mean position in training |", "|---|---|---|---|---|"]
    for r in sorted(found["rows"], key=lambda r: -r["online"]):
        lines.append(f"| {r['label']} | {r['online']:.3f} | {r['labels']:.0f} | {r['label_attempt']:.2f} | "
                     f"{r['label_position']:.2f} |")
    lines.append("")
    for k, c in found["rho_with_online"].items():
        lines.append(f"- rho(online, {k}) = {c['rho']:+.2f} [{c['low']:+.2f}, {c['high']:+.2f}] over {c['points']}")
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) != 2 or not (Path(sys.argv[1]) / "candidates.parquet").exists():
        raise SystemExit("usage: python docs/tuning/allocation.py <a finished tune study's folder>")
    folder = Path(sys.argv[1])
    found = measure(folder)
    out = Path(__file__).with_name(f"allocation-{folder.name}.json")
    out.write_text(json.dumps(found, indent=1) + "\n")
    print(markdown(found))


if __name__ == "__main__":
    main()
