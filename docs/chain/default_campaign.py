"""The default campaign's chain error at 20 or more seeds a point (issue 49.3; 36 committed), from the committed curves.

    python docs/chain/default_campaign.py [--json docs/chain/default-campaign.json]

It reads ``docs/chain/default-campaign-curves.parquet`` (``default_campaign_runs.py export`` writes it from the
online runs and chain cells) and compares as ``validate`` does (``validate.analysis``: outcomes, then each point's
paired difference with its interval), over the seeds both sides have.

Per point (policy x budget; final held-out success and the mean of the last three evaluations): the chain's
error (chain - online, paired by seed, with validate's interval) and whether it lies within +-0.05 with an interval
of half-width <= 0.05 (issue 49's target: 8 of 9 the floor, 9 the moonshot). Then the trust figure against the
error: Spearman's rho between a point's |error| and its cells' mean ``boundary_share`` / ``unsure_share`` over the
points; and the per-seed correlation of chain and online *within* each point (one policy at one budget, the same
seed and cubes; the PPI decision of issue 49.5 needs >= 0.5), with its median over points and the pooled one.
Only reads; prints Markdown.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scipy.stats import pearsonr, spearmanr

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

BAND = 0.05
PPI_BAR = 0.5
LAST_K = 3  # validate's steady outcome: the mean of the last three evaluations
CURVES = Path(__file__).with_name("default-campaign-curves.parquet")


def read(curves: Path, mode: str) -> tuple[list[dict], dict, dict]:
    from sparq_replay.replay.terms import ReplayMode
    from sparq_replay.validate.analysis import compare, outcomes

    rows = pq.read_table(curves).to_pylist()
    per = outcomes(rows, LAST_K)
    both = ({(r["policy"], r["budget_pct"], r["seed"]) for r in per if r["source"] == "online:log"}
            & {(r["policy"], r["budget_pct"], r["seed"]) for r in per if r["source"] == f"replay:{mode}"})
    per = [r for r in per if (r["policy"], r["budget_pct"], r["seed"]) in both]  # each side on the paired seeds
    policies = sorted({r["policy"] for r in rows})
    budgets = sorted({r["budget_pct"] for r in rows})
    summary = compare(per, (ReplayMode(mode),), ("log",), policies, budgets)
    per_seed = {(r["source"], r["policy"], r["budget_pct"], r["seed"]): r for r in per}
    cells = {(r["policy"], r["budget_pct"], r["seed"]): r for r in rows if r["source"] == f"replay:{mode}"
             and (r["policy"], r["budget_pct"], r["seed"]) in both}
    return summary, per_seed, cells


def within_point(per_seed: dict, mode: str, policy: str, budget: float, outcome: str) -> tuple[float, int]:
    seeds = sorted(s for (src, p, b, s) in per_seed if (src, p, b) == (f"replay:{mode}", policy, budget)
                   and ("online:log", policy, budget, s) in per_seed)
    a = [per_seed[(f"replay:{mode}", policy, budget, s)][outcome] for s in seeds]
    b = [per_seed[("online:log", policy, budget, s)][outcome] for s in seeds]
    if len(seeds) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan"), len(seeds)
    return float(pearsonr(a, b)[0]), len(seeds)


def analyse(curves: Path, mode: str) -> dict:
    summary, per_seed, cells = read(curves, mode)
    out: dict = {"mode": mode, "outcomes": {}}
    for outcome in ("final", "steady"):
        points = []
        for r in sorted((r for r in summary if r["outcome"] == outcome), key=lambda r: (r["budget_pct"], r["policy"])):
            mine = [c for (p, b, _), c in cells.items() if (p, b) == (r["policy"], r["budget_pct"])]
            half = (r["diff_ci_high"] - r["diff_ci_low"]) / 2
            rho_within, n = within_point(per_seed, mode, r["policy"], r["budget_pct"], outcome)
            points.append({
                "policy": r["policy"], "budget_pct": r["budget_pct"], "seeds": r["paired_seeds"],
                "online": r["online"], "replay": r["replay_mean"], "error": r["diff"], "error_low": r["diff_ci_low"],
                "error_high": r["diff_ci_high"], "half_width": half,
                "met": abs(r["diff"]) <= BAND and half <= BAND, "within": abs(r["diff"]) <= BAND,
                "boundary_share": float(np.nanmean([c["boundary_share"] for c in mine])) if mine else float("nan"),
                "unsure_share": float(np.nanmean([c["unsure_share"] for c in mine])) if mine else float("nan"),
                "within_point_r": rho_within, "within_point_seeds": n})
        err = [abs(p["error"]) for p in points]
        trust = {m: float(spearmanr(err, [p[m] for p in points])[0]) if len(points) > 2 else float("nan")
                 for m in ("boundary_share", "unsure_share")}
        pooled_a = [per_seed[k][outcome] for k in per_seed if k[0] == f"replay:{mode}"
                    and ("online:log", *k[1:]) in per_seed]
        pooled_b = [per_seed[("online:log", *k[1:])][outcome] for k in per_seed if k[0] == f"replay:{mode}"
                    and ("online:log", *k[1:]) in per_seed]
        within = [p["within_point_r"] for p in points if not np.isnan(p["within_point_r"])]
        out["outcomes"][outcome] = {
            "points": points, "met": sum(p["met"] for p in points), "within": sum(p["within"] for p in points),
            "n_points": len(points), "mean_abs_error": float(np.mean(err)) if err else float("nan"),
            "spearman_abs_error": trust,
            "within_point_r_median": float(np.median(within)) if within else float("nan"),
            "pooled_r": float(pearsonr(pooled_a, pooled_b)[0]) if len(pooled_a) > 2 else float("nan"),
            "ppi": bool(within) and float(np.median(within)) >= PPI_BAR}
    return out


def markdown(result: dict) -> str:
    lines = []
    for outcome, got in result["outcomes"].items():
        lines += [f"**{outcome}** ({'final evaluation' if outcome == 'final' else 'mean of the last three'}): "
                  f"{got['met']} of {got['n_points']} points within ±{BAND} with a half-width ≤ {BAND} "
                  f"({got['within']} within ±{BAND} on the mean); mean |error| {got['mean_abs_error']:.3f}", "",
                  "| budget | policy | seeds | online | chain | chain − online [95 %] | half-width | near boundary | "
                  "unsure | r within point |", "|---|---|---|---|---|---|---|---|---|---|"]
        for p in got["points"]:
            lines.append(f"| {p['budget_pct']:g} % | {p['policy']} | {p['seeds']} | {p['online']:.3f} | "
                         f"{p['replay']:.3f} | {p['error']:+.3f} [{p['error_low']:+.3f}, {p['error_high']:+.3f}] | "
                         f"{p['half_width']:.3f} | {p['boundary_share']:.3f} | {p['unsure_share']:.3f} | "
                         f"{p['within_point_r']:+.2f} |")
        s = got["spearman_abs_error"]
        lines += ["", f"Spearman of |error| with the near-boundary share {s['boundary_share']:+.2f}, with the unsure "
                  f"share {s['unsure_share']:+.2f} (over {got['n_points']} points); per-seed r within a point: median "
                  f"{got['within_point_r_median']:+.2f}, pooled over points {got['pooled_r']:+.2f}; PPI "
                  f"{'admitted' if got['ppi'] else 'not admitted'} (bar: median ≥ {PPI_BAR}).", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=Path, default=CURVES)
    parser.add_argument("--mode", default="chain")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result = analyse(args.curves, args.mode)
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(markdown(result))


if __name__ == "__main__":
    main()
