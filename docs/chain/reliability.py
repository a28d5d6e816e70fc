"""How far a screen's rho can reach: the reliability of the online scores and of the replay scores, by split
halves of their own seeds (no new run), and what the chain's rho would be without the noise of either.

For a finished ``tune --screen replay --online-top 0 --pruner none`` study folder: the 16 candidates' online
outcome per seed (``online-runs.parquet``) and replay success per seed (the study's cells). For every split of
the seeds into two halves, Spearman's rho between the candidates' half means; the mean over splits, stepped up to
the full seed count by Spearman–Brown (``2r / (1 + r)``), is each score's reliability; the observed rho over
``sqrt(online reliability × replay reliability)`` is the rho the noise attenuates (Spearman's correction for
attenuation, applied to ranks: an approximation, a diagnostic; no default rests on it). Also the per-seed
correlation of a chain cell with the online run of the same seed (seeds both have), over candidates and seeds.

    python docs/chain/reliability.py <study folder> [<study folder> ...]
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scipy.stats import pearsonr, spearmanr

from sparq_replay.stats.correlation import rank_correlation
from sparq_replay.tune.plan import TunePlan
from sparq_replay.tune.screen import CellCache, cells_of
from sparq_replay.tune.space import settings_of


def split_half(per_seed: dict[int, dict[int, float]]) -> float:
    """Spearman–Brown reliability of candidate means over the seeds (mean over every split into halves)."""
    seeds = sorted(next(iter(per_seed.values())))
    cands = sorted(per_seed)
    half = len(seeds) // 2
    rs = []
    for a in itertools.combinations(seeds, half):
        if seeds[0] not in a:  # each split once
            continue
        b = [s for s in seeds if s not in a]
        ma = [np.mean([per_seed[c][s] for s in a]) for c in cands]
        mb = [np.mean([per_seed[c][s] for s in b]) for c in cands]
        rs.append(spearmanr(ma, mb).statistic)
    r = float(np.mean(rs))
    return 2 * r / (1 + r)


def study(folder: Path) -> dict:
    record = json.loads((folder / "tune.json").read_text())
    plan = TunePlan(**{k: tuple(v) if isinstance(v, list) else v for k, v in record.items()
                       if k in TunePlan.__dataclass_fields__})
    cands = [r for r in pq.read_table(folder / "candidates.parquet").to_pylist() if r["candidate"] >= 0]
    runs = pq.read_table(folder / "online-runs.parquet").to_pylist()
    online = {c["candidate"]: {r["seed"]: r["outcome_so_far"] for r in runs if r["candidate"] == c["candidate"]}
              for c in cands}
    cache = CellCache(folder)
    replay = {c["candidate"]: {s.seed: cache.row(s)["success_rate"]
                               for s in cells_of(plan, plan.policy, settings_of(json.loads(c["settings"])))}
              for c in cands}
    rel_online, rel_replay = split_half(online), split_half(replay)
    names = sorted(online)
    rho = rank_correlation([np.mean(list(replay[c].values())) for c in names],  # as the study's summary
                           [np.mean(list(online[c].values())) for c in names]).rho
    shared = sorted(set(next(iter(online.values()))) & set(next(iter(replay.values()))))
    pairs = [(replay[c][s], online[c][s]) for c in names for s in shared]
    within = [(replay[c][s] - np.mean([replay[c][t] for t in shared]), online[c][s] - np.mean([online[c][t] for t in shared]))
              for c in names for s in shared]
    return {"log": plan.log_run_id, "candidates": len(names), "online_seeds": len(next(iter(online.values()))),
            "replay_seeds": len(next(iter(replay.values()))), "rho": float(rho),
            "online_reliability": rel_online, "replay_reliability": rel_replay,
            "rho_disattenuated": float(rho / np.sqrt(rel_online * rel_replay)),
            "shared_seeds": shared, "per_seed_r": float(pearsonr(*zip(*pairs, strict=True)).statistic),
            "per_seed_r_within_candidate": float(pearsonr(*zip(*within, strict=True)).statistic)}


def main() -> None:
    print(json.dumps([study(Path(folder)) for folder in sys.argv[1:]], indent=1))


if __name__ == "__main__":
    main()
