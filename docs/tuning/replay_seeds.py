"""What a cheaper screen would have found: a finished study's replay scores recomputed from k of its replay seeds.

For each k, ``DRAWS`` random subsets of k of the study's replay seeds (seeded): each candidate's replay score is
its mean over the subset's cells (the study's own cells, read, not made again), and against the study's online
scores: Spearman's rho, whether the replay's top-1 is the online best, whether its top ``REGRET_K`` hold it. The
screen's cost at k seeds is (candidates + 2) x k cells. No run is made: this reads the study's folder.

    python docs/tuning/replay_seeds.py /path/to/results/tune-quick   # writes docs/tuning/replay-seeds-tune-quick.json
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sparq_replay.stats.correlation import rank_correlation  # noqa: E402
from sparq_replay.tune.measure import REGRET_K  # noqa: E402
from sparq_replay.tune.plan import RECORD, TunePlan  # noqa: E402
from sparq_replay.tune.screen import CellCache, cells_of  # noqa: E402
from sparq_replay.tune.space import settings_of  # noqa: E402

DRAWS = 400
SEED = 0


def main() -> None:
    if len(sys.argv) != 2 or not (Path(sys.argv[1]) / "candidates.parquet").exists():
        raise SystemExit("usage: python docs/tuning/replay_seeds.py <a finished tune study's folder>")
    folder = Path(sys.argv[1]).resolve()
    asked = json.loads((folder / RECORD).read_text())
    fields = {f.name for f in dataclasses.fields(TunePlan)}
    plan = TunePlan(**{k: (tuple(v) if k == "rungs" else v) for k, v in asked.items() if k in fields})
    rows = [r for r in pq.read_table(folder / "candidates.parquet").to_pylist() if r["candidate"] >= 0]
    cache = CellCache(folder)
    per_seed = {r["candidate"]: np.array([cache.row(s)["success_rate"] for s in
                                          cells_of(plan, plan.policy, settings_of(json.loads(r["settings"])))])
                for r in rows}
    online = {r["candidate"]: r["online"] for r in rows}
    cands = sorted(per_seed)
    best = max(cands, key=lambda c: (online[c], -c))
    rng = np.random.default_rng(SEED)
    out = []
    for k in range(1, plan.replay_seeds + 1):
        draws = 1 if k == plan.replay_seeds else DRAWS
        rhos, top1, topk = [], [], []
        for _ in range(draws):
            pick = rng.choice(plan.replay_seeds, k, replace=False)
            score = {c: float(per_seed[c][pick].mean()) for c in cands}
            rhos.append(rank_correlation([score[c] for c in cands], [online[c] for c in cands], resamples=0).rho)
            order = sorted(cands, key=lambda c: (-score[c], c))
            top1.append(order[0] == best)
            topk.append(best in order[:REGRET_K])
        out.append({"seeds": k, "draws": draws, "rho_mean": float(np.mean(rhos)), "rho_p5": float(np.percentile(rhos, 5)),
                    "rho_p95": float(np.percentile(rhos, 95)), "top1_is_best": float(np.mean(top1)),
                    f"best_in_top{REGRET_K}": float(np.mean(topk)), "cells": (len(cands) + 2) * k})
        print(f"{k:2d} seeds: rho {out[-1]['rho_mean']:.2f} ({out[-1]['rho_p5']:.2f}-{out[-1]['rho_p95']:.2f}), "
              f"top-1 the online best {out[-1]['top1_is_best']:.0%}, best in the top {REGRET_K} "
              f"{out[-1][f'best_in_top{REGRET_K}']:.0%}, {out[-1]['cells']} cells")
    Path(__file__).with_name(f"replay-seeds-{folder.name}.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
