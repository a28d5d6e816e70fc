"""The chain replay's error map and its per-seed tracking, from the validations ``docs/fidelity/error_map.sh`` wrote
with ``REPLAY=logged,chain`` (docs/chain.md, "Measured").

    python docs/chain/measure.py --data <the DATA folder of error_map.sh>

Per replay mode: the points (reward x base log x policy x budget, final held-out success, replay - online paired by
seed) within +-0.05, the intervals that hold 0, and the per-seed correlation (Pearson and Spearman, over every
(point, seed) pair) between a cell's final success and its online run's — of the same seed and cubes. Writes
``error-map-<mode>.parquet`` beside this script for docs/chain/defaults_rule.py.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.stats import pearsonr

REWARDS = {"quick": "paper's shaping", "quick-sparse-1k": "no shaping (1,000 steps)", "aim-1k": "aim observed (1,000 steps)"}
BASES = {"no_oracle-s0": "no_oracle", "random-s0": "random 10 %", "always-s0": "always 10 %"}
BAND = 0.05


def points(data: Path, mode: str) -> tuple[list[dict], list[tuple[float, float, str]], list[str]]:
    out, pairs, missing = [], [], []
    for name, reward in REWARDS.items():
        for suffix, base in BASES.items():
            folder = data / "results" / f"validate-{name}-{suffix}"
            if not (folder / "summary.parquet").exists():
                missing.append(folder.name)
                continue
            for r in pq.read_table(folder / "summary.parquet").to_pylist():
                if (r["outcome"], r["cubes"], r["replay"]) == ("final", "log", mode):
                    out.append({"reward": reward, "base": base, "policy": r["policy"], "budget_pct": r["budget_pct"],
                                "online": r["online"], "replay": r["replay_mean"], "error": r["diff"],
                                "error_low": r["diff_ci_low"], "error_high": r["diff_ci_high"],
                                "seeds": r["paired_seeds"]})
            online = {(r["policy"], r["budget_pct"], r["seed"]): r["final"]
                      for r in pq.read_table(folder / "validation.parquet").to_pylist() if r["source"] == "online:log"}
            cells = folder / f"replay-{mode}" / "frontier.parquet"
            for c in pq.read_table(cells).to_pylist() if cells.exists() else []:
                key = (c["policy"], c["budget_pct"], c["seed"])
                if key in online:
                    pairs.append((c["success_rate"], online[key], f"{name}/{suffix}/{key[0]}/{key[1]:g}"))
    return out, pairs, missing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--modes", default="logged,chain")
    args = parser.parse_args()
    for mode in args.modes.split(","):
        rows, pairs, missing = points(args.data, mode)
        if missing:
            print(f"{mode}: not finished (left out): {', '.join(missing)}")
        if not rows:
            continue
        within = sum(abs(r["error"]) <= BAND for r in rows)
        holds0 = sum(r["error_low"] <= 0 <= r["error_high"] for r in rows)
        x = np.array([a for a, _, _ in pairs])
        y = np.array([b for _, b, _ in pairs])
        point = np.array([k for _, _, k in pairs])
        pear = pearsonr(x, y)[0] if len(x) > 2 and x.std() > 0 and y.std() > 0 else float("nan")
        # Within a point: each side less its point's mean over seeds, so that the levels of the points (which differ
        # by reward and policy) do not make the correlation; this is whether a cell tracks its own run's seed.
        rx, ry = x.copy(), y.copy()
        for k in set(point):
            rx[point == k] -= x[point == k].mean()
            ry[point == k] -= y[point == k].mean()
        within_r = pearsonr(rx, ry)[0] if len(x) > 2 and rx.std() > 0 and ry.std() > 0 else float("nan")
        print(f"{mode}: within +-{BAND}: {within} of {len(rows)} points; intervals holding 0: {holds0}; correlation "
              f"with the online run of the same seed and cubes over {len(x)} pairs: Pearson {pear:+.2f} over all "
              f"(the points' levels included), {within_r:+.2f} within points (seed by seed)")
        for reward in REWARDS.values():
            sub = [r for r in rows if r["reward"] == reward]
            if sub:
                print(f"  {reward}: " + " ".join(f"{r['base'][:6]}/{r['policy'][:3]}{r['budget_pct']:g} {r['error']:+.3f}"
                                            for r in sub))
        pq.write_table(pa.Table.from_pylist(rows), Path(__file__).resolve().parent / f"error-map-{mode}.parquet")


if __name__ == "__main__":
    main()
