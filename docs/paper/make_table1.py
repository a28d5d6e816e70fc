"""Table 1 at 50,000 steps over seeds 0-2, from the runs' per-run rows.

The runs of seeds 0 and 1 (but seed 1's sparq) were made in earlier sessions on another machine; what is left of
them is their tables in this folder: ``table1-seed0.csv`` (one row per policy, seed 0) and
``table1-seeds0-1-partial.csv`` (the mean of seeds 0 and 1 for no_oracle, random and always), from which seed 1's
rows follow exactly (2 x mean - seed 0). Every other run is read from a runs folder (``--runs``) with the
package's own Table 1 query. The result: ``table1-runs.csv`` (one row per run) and ``table1-seeds0-2.csv`` (mean
and 95 % bootstrap interval over the seeds each policy has), Figure 2a over every run's evaluations
(``evals-paper-<policy>-s<seed>.csv``, ``figure2a-50k-seeds.png``), and the table in Markdown on stdout.

    python docs/paper/make_table1.py --runs /root/sparq-runs
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import polars as pl
import pyarrow.csv as pacsv

from sparq_replay.db import connect
from sparq_replay.report.charts import learning_curves_chart, save_chart
from sparq_replay.report.cohorts import choose
from sparq_replay.report.paper import online_runs, summarise_online
from sparq_replay.report.tables import paper_table

HERE = Path(__file__).parent
METRICS = ("success_rate", "budget_pct_episode", "cost_adj_return", "queries_per_success", "final_dist_median",
           "final_dist_mad", "budget_pct_steps")


def _read(name: str) -> dict[str, dict[str, str]]:
    with open(HERE / name) as fh:
        return {r["policy"]: r for r in csv.DictReader(fh)}


def earlier_rows() -> list[dict[str, object]]:
    """Seed 0 of every policy and seed 1 of those the two-seed table holds, from the saved tables."""
    seed0, both = _read("table1-seed0.csv"), _read("table1-seeds0-1-partial.csv")
    rows: list[dict[str, object]] = []
    for policy, r in seed0.items():
        rows.append({"run_id": f"paper-{policy}-s0", "policy": policy, "seed": 0, "steps": int(r["steps"]),
                     **{m: float(r[m]) for m in METRICS}})
        if int(both[policy]["seeds"]) == 2:
            rows.append({"run_id": f"paper-{policy}-s1", "policy": policy, "seed": 1, "steps": int(r["steps"]),
                         **{m: round(2 * float(both[policy][m]) - float(r[m]), 12) for m in METRICS}})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="the folder of the runs made since")
    args = ap.parse_args()
    rows = earlier_rows()
    known = {r["run_id"] for r in rows}
    cohort = choose(args.runs, "paper")
    for r in online_runs(connect(args.runs), cohort.run_ids):
        if r["run_id"] not in known and r["steps"] == 50_000:
            rows.append({"run_id": r["run_id"], "policy": r["policy"], "seed": r["seed"], "steps": r["steps"],
                         **{m: r[m] for m in METRICS}})
    rows.sort(key=lambda r: (str(r["policy"]), int(r["seed"])))  # type: ignore[call-overload]
    with open(HERE / "table1-runs.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = summarise_online(rows)
    pacsv.write_csv(summary, HERE / "table1-seeds0-2.csv")
    seeds = {p: sorted(int(r["seed"]) for r in rows if r["policy"] == p) for p in {str(r["policy"]) for r in rows}}
    title = "Table 1 at 50,000 steps; seeds per policy: " + "; ".join(f"{p} {s}" for p, s in sorted(seeds.items()))
    print(paper_table(summary, title).render("markdown"))
    evals = pl.concat([pl.read_csv(f) for f in sorted(HERE.glob("evals-paper-*-s*.csv"))], how="diagonal_relaxed")
    save_chart(learning_curves_chart(evals.select("policy", "seed", "step", "success_rate")), HERE / "figure2a-50k-seeds")
    for stem in ("html", "svg"):
        (HERE / f"figure2a-50k-seeds.{stem}").unlink()  # the PNG is the figure the docs show


if __name__ == "__main__":
    main()
