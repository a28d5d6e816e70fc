"""The runs behind the default campaign's chain error at 20 or more seeds a point (issue 49.3; 36 committed), resumable.

The online runs (random, always, SPARQ at 5, 10 and 20 %, learner seeds 1-20, the quick log's cubes) and the chain
cells of the same policies, budgets and seeds, laid out as ``sparq-replay validate --cubes log --replay chain``
lays them out, so that a validation of that folder reads them. Run from a data folder holding the quick log
(``sparq-replay collect --config quick --runs runs``)::

    python docs/chain/default_campaign_runs.py online --jobs 2     # the online runs, seed by seed
    python docs/chain/default_campaign_runs.py chain               # the chain cells, seeds 1-10 then 11-20
    python docs/chain/default_campaign_runs.py export              # docs/chain/default-campaign-curves.parquet

``--seeds N`` takes the campaign to learner seeds 1-N (default 20; issue 49's half-width target wants about 36).

Every run is seeded, so a run made on another AVX2 machine is the run made here (docs/reproducibility.md): a later
session on a new machine runs only what the committed curves file lacks (``online`` and ``chain`` skip the
(policy, budget, seed) it holds) and ``export`` merges the new ones into it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

CURVES = Path(__file__).with_name("default-campaign-curves.parquet")
POLICIES, BUDGETS, SEEDS = ("random", "always", "sparq"), (5.0, 10.0, 20.0), 20
LOG, OUT = Path("runs/quick-no_oracle-s0"), Path("results/validate20-quick")
TRUST = ("model_attempts", "boundary_share", "unsure_share")


def _have(source: str) -> set[tuple[str, float, int]]:
    if not CURVES.exists():
        return set()
    return {(r["policy"], r["budget_pct"], r["seed"]) for r in pq.read_table(CURVES).to_pylist() if r["source"] == source}


def _plan() -> tuple[Any, Any]:
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.terms import ReplayMode
    from sparq_replay.validate.plan import ValidationPlan, ValidationSettings

    log = load_replay_log(LOG)
    plan = ValidationPlan.for_log(LOG, log, POLICIES, BUDGETS, SEEDS,
                                  ValidationSettings(cubes=("log",), replays=(ReplayMode.CHAIN,)))
    return log, plan


def _say(what: str, t0: float) -> Callable[..., None]:
    return lambda done, total, *_: print(f"{time.strftime('%H:%M:%S')} {what} {done}/{total} {time.time() - t0:.0f}s",
                                         flush=True)


def online(jobs: int) -> None:
    from sparq_replay.cluster.pool import LocalPool
    from sparq_replay.online.runs import run_online

    log, plan = _plan()
    have = _have("online:log")
    runs = sorted((r for r in plan.online_runs(log, OUT.resolve()) if (r.policy, r.budget_pct, r.seed) not in have),
                  key=lambda r: (r.seed, r.budget_pct, POLICIES.index(r.policy)))
    pool = LocalPool(jobs)
    run_online(runs, pool, _say("online", time.time()))
    pool.close()


def chain() -> None:
    from sparq_replay.replay.frontier import FrontierStore, run_unfinished
    from sparq_replay.replay.runner import LocalRunner
    from sparq_replay.replay.terms import ReplayMode

    log, plan = _plan()
    full, have = plan.frontier_plan(log, ReplayMode.CHAIN), {s for _, _, s in _have("replay:chain")}
    t0 = time.time()
    for part in (full.seeds[i:i + 10] for i in range(0, len(full.seeds), 10)):
        part = tuple(s for s in part if s not in have)
        if part:
            store = FrontierStore(OUT / "replay-chain", dataclasses.replace(full, seeds=part), log)
            run_unfinished(store, LocalRunner(1), _say("chain", t0))


def export() -> None:
    """Every finished online run's and chain cell's evaluations (with the cell's trust figure) into the committed
    curves file, beside what it already holds."""
    from sparq_replay.log.manifest import Manifest
    from sparq_replay.log.reader import open_run

    rows = pq.read_table(CURVES).to_pylist() if CURVES.exists() else []
    known = {(r["source"], r["policy"], r["budget_pct"], r["seed"]) for r in rows}
    for run_dir in sorted(p for p in (OUT / "online" / "log").glob("b*/*") if (p / "manifest.json").exists()):
        m = Manifest.load(run_dir)
        if m.status != "complete":
            continue
        budget = float(m.config["query"]["budget_pct"])
        if ("online:log", m.policy, budget, m.seed) in known:
            continue
        for e in open_run(run_dir, require_complete=True).read("evals").to_pylist():
            rows.append({"source": "online:log", "policy": m.policy, "budget_pct": budget, "seed": m.seed,
                         "step": e["step"], "success_rate": e["success_rate"],
                         **{t: None for t in TRUST}})
    cells = OUT / "replay-chain" / "cells"
    for marker in sorted(cells.glob("*.frontier.parquet")):
        row = pq.read_table(marker).to_pylist()[0]
        key = ("replay:chain", row["policy"], row["budget_pct"], row["seed"])
        if key in known:
            continue
        curve = pq.read_table(cells / marker.name.replace(".frontier.", ".curves.")).to_pylist()
        for c in curve:
            rows.append({"source": "replay:chain", "policy": row["policy"], "budget_pct": row["budget_pct"],
                         "seed": row["seed"], "step": c["step"], "success_rate": c["success_rate"],
                         **{t: row[t] for t in TRUST}})
    schema = pa.schema([("source", pa.string()), ("policy", pa.string()), ("budget_pct", pa.float64()),
                        ("seed", pa.int64()), ("step", pa.int64()), ("success_rate", pa.float64()),
                        ("model_attempts", pa.int64()), ("boundary_share", pa.float64()),
                        ("unsure_share", pa.float64())])
    rows.sort(key=lambda r: (r["source"], r["budget_pct"], r["policy"], r["seed"], r["step"]))
    pq.write_table(pa.Table.from_pylist(rows, schema=schema), CURVES)
    done = {(r["source"], r["policy"], r["budget_pct"], r["seed"]) for r in rows}
    for source in ("online:log", "replay:chain"):
        print(f"{source}: {sum(k[0] == source for k in done)} (of {len(POLICIES) * len(BUDGETS) * SEEDS} at seeds 1-{SEEDS})")


def main() -> None:
    global SEEDS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("online", "chain", "export"))
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--seeds", type=int, default=SEEDS, help="learner seeds 1-N (default 20)")
    args = parser.parse_args()
    SEEDS = args.seeds
    import sparq_replay  # noqa: F401  (first: it pins the numerics before torch loads)

    torch = sys.modules.get("torch") or __import__("torch")
    torch.set_num_threads(1)
    {"online": lambda: online(args.jobs), "chain": chain, "export": export}[args.what]()


if __name__ == "__main__":
    main()
