"""The explainer's replay findings measured again online, with the replay's view beside them.

Label efficiency, placement headroom and forgetting rest on replay cells, whose error on this task is larger than
the differences they explain (docs/fidelity.md). Here each is computed by the replay finding's own function
(``findings.label_efficiency``, ``findings.forgetting``) twice: on online runs of the log's config on the log's cubes
(``online.online_config``, learner seeds from the log's seed + 1, laid out as ``validate``, ``frontier --online``
and the interventions lay them out, so runs of the same policy, budget and seed are shared), and on replay cells of
the same policies and budgets. Then, for every number both sides have, replay minus online with its 95 % bootstrap
interval (unpaired: the two sides' seeds are different learners) and the replay verdict (``stats.replay_verdict``).

The designs, fixed before any run:

* label efficiency: no_oracle and random at :func:`online_grid` (two budgets below the smallest requested one,
  the largest / 20 and / 8, then the requested budgets: those are the online frontier's, so its runs serve here);
* placement headroom: SPARQ and uncertainty against random at the two smallest requested budgets, paired by seed
  on each side. ``hindsight`` and the searched ceiling choose from how the logged run turned out: no online run
  can stand for them, so the online headroom is that of the causal policies only;
* forgetting: random, SPARQ, uncertainty and always at the smallest requested budget.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import altair as alt
import numpy as np
import polars as pl
from scipy.stats import bootstrap

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import cube_seed_of, safe_name
from sparq_replay.explain.findings import drops_by_seed, forgetting, label_efficiency
from sparq_replay.log.reader import open_run
from sparq_replay.online.runs import OnlineRun, online_config, online_evals, run_online
from sparq_replay.replay.frontier import FrontierStore, run_unfinished
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.report.writer import Finding
from sparq_replay.rows import JsonObject, Row
from sparq_replay.stats.intervals import BASELINE, by_seed, format_interval, format_number, judge, paired, replay_verdict

HEADROOM_POLICIES = ("sparq", "uncertainty")
FORGETTING_POLICIES = ("random", "sparq", "uncertainty", "always")


def online_grid(requested: Sequence[float]) -> tuple[float, ...]:
    """Label efficiency's budgets online (% of steps): the largest requested / 20 and / 8, and the requested."""
    top = max(requested)
    return tuple(sorted({round(top / 20, 4), round(top / 8, 4), *map(float, requested)}))


def headroom_budgets(requested: Sequence[float]) -> tuple[float, ...]:
    return tuple(sorted(set(map(float, requested)))[:2])


def replay_groups(requested: Sequence[float]) -> list[tuple[tuple[str, ...], tuple[float, ...]]]:
    """:func:`designs` as (policies, budgets) products, the shape a replay frontier plan takes."""
    return [(("no_oracle", "random"), online_grid(requested)),
            ((BASELINE, *HEADROOM_POLICIES), headroom_budgets(requested)),
            (FORGETTING_POLICIES, (float(min(requested)),))]


def replay_side(stores: Iterable[FrontierStore], runner: CellRunner,
                progress: Callable[[int, int], None] | None = None) -> dict[str, list[Row]]:
    """The replay's side: each store's missing cells run, then their ``rows`` (frontier rows), ``curves`` and
    ``queries``, each cell once however many stores hold it."""
    out: dict[str, list[dict[str, Any]]] = {"rows": [], "curves": [], "queries": []}
    seen: set[tuple[Any, ...]] = set()
    for store in stores:
        run_unfinished(store, runner, lambda d, t, _s: progress(d, t) if progress else None)
        for key, table in (("rows", "frontier"), ("curves", "curves"), ("queries", "queries")):
            for r in store.load(table).to_pylist():
                mark = (key, r["policy"], r["budget_pct"], r["seed"], r.get("step"))
                if mark not in seen:
                    seen.add(mark)
                    out[key].append(r)
    return out


def designs(requested: Sequence[float]) -> list[tuple[str, float]]:
    """Every (policy, budget) the counterparts need, no_oracle at budget 0."""
    cells = [("no_oracle", 0.0), *(("random", b) for b in online_grid(requested))]
    cells += [(p, b) for b in headroom_budgets(requested) for p in HEADROOM_POLICIES]
    cells += [(p, min(requested)) for p in FORGETTING_POLICIES]
    return sorted(set(cells), key=lambda c: (c[1], c[0]))


def plan_runs(log: ReplayLog, folder: Path, requested: Sequence[float], seeds: tuple[int, ...]) -> list[OnlineRun]:
    """The online runs of every design cell on the log's cubes, under ``folder/online/log/b<budget>``."""
    cube_seed = cube_seed_of(log.config, log.run.manifest.seed)
    root = Path(folder).resolve() / "online" / "log"
    return [OnlineRun("log", policy, budget, s, root / safe_name(f"b{budget:g}"),
                      online_config(log.config, log.steps, cube_seed, budget, policy, s))
            for policy, budget in designs(requested) for s in seeds]


def online_side(runs: Sequence[OnlineRun]) -> dict[str, list[Row]]:
    """Finished runs as the replay's tables are: ``rows`` (policy, budget, seed, final success), ``curves`` (every
    evaluation) and ``queries`` (every queried step)."""
    curves = online_evals(runs)
    by_cell = _by_cell(curves)
    rows, queries = [], []
    for run in runs:
        last = max(by_cell[(run.policy, run.budget_pct, run.seed)])
        rows.append({"policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed, "success_rate": last[1]})
        steps = open_run(run.run_dir, require_complete=True).read("steps").select(["step", "queried"]).to_pydict()
        queries += [{"policy": run.policy, "budget_pct": run.budget_pct, "seed": run.seed, "step": s}
                    for s, q in zip(steps["step"], steps["queried"], strict=True) if q]
    return {"rows": rows, "curves": curves, "queries": queries}


@dataclass(frozen=True)
class Gap:
    """Replay minus online (unpaired means, percentile-bootstrap 95 % interval) and the replay verdict."""

    replay: float
    online: float
    diff: float
    low: float
    high: float
    replay_seeds: int
    online_seeds: int

    @property
    def verdict(self) -> str:
        return replay_verdict(self.low, self.high)

    def as_dict(self) -> JsonObject:
        return {"replay": self.replay, "online": self.online, "diff": self.diff, "low": self.low,
                "high": self.high, "replay_seeds": self.replay_seeds, "online_seeds": self.online_seeds,
                "verdict": self.verdict}


def gap(replay: Sequence[float], online: Sequence[float], seed: int = 0) -> Gap:
    """Replay minus online over independent seeds: each side resampled on its own (scipy's two-sample
    bootstrap, 10,000 resamples); NaN bounds with fewer than 2 values a side."""
    r, o = np.asarray(replay, dtype=np.float64), np.asarray(online, dtype=np.float64)
    diff = float(r.mean() - o.mean()) if len(r) and len(o) else math.nan
    low = high = math.nan
    if len(r) >= 2 and len(o) >= 2:
        if np.ptp(r) == 0 and np.ptp(o) == 0:
            low = high = diff
        else:
            res = bootstrap((r, o), lambda a, b, axis=-1: a.mean(axis=axis) - b.mean(axis=axis), paired=False,
                            vectorized=True, n_resamples=10_000, method="percentile",
                            rng=np.random.default_rng(seed))
            low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return Gap(float(r.mean()) if len(r) else math.nan, float(o.mean()) if len(o) else math.nan, diff, low, high,
               len(r), len(o))


def _values(rows: list[dict[str, Any]], policy: str, budget_pct: float) -> list[float]:
    return list(by_seed(rows, "success_rate", policy=policy, budget_pct=budget_pct).values())


def compare(online: dict[str, list[dict[str, Any]]], replay: dict[str, list[dict[str, Any]]], steps: int,
            requested: Sequence[float]) -> JsonObject:
    """Every number both sides have: success on the label grid, the headroom differences, the forgetting drops."""
    grid = online_grid(requested)
    low = min(requested)
    out: dict[str, Any] = {"grid": [], "headroom": [], "forgetting": []}
    for policy, b in [("no_oracle", 0.0), *(("random", b) for b in grid)]:
        g = gap(_values(replay["rows"], policy, b), _values(online["rows"], policy, b))
        out["grid"].append({"policy": policy, "budget_pct": b, "labels": round(b / 100 * steps), **g.as_dict()})
    for b in headroom_budgets(requested):
        for policy in HEADROOM_POLICIES:
            sides = {}
            for name, side in (("replay", replay), ("online", online)):
                base = by_seed(side["rows"], "success_rate", policy=BASELINE, budget_pct=b)
                mine = by_seed(side["rows"], "success_rate", policy=policy, budget_pct=b)
                d = paired(mine, base)
                sides[name] = {"diff": d.mean, "low": d.low, "high": d.high, "seeds": d.seeds,
                               "verdict": judge(*d.interval).kind,
                               "per_seed": [mine[s] - base[s] for s in sorted(set(mine) & set(base))]}
            g = gap(sides["replay"].pop("per_seed"), sides["online"].pop("per_seed"))
            out["headroom"].append({"policy": policy, "budget_pct": b, "replay": sides["replay"],
                                    "online": sides["online"], "replay_minus_online": g.as_dict()})
    for policy in FORGETTING_POLICIES:
        r, o = (drops_by_seed(side["curves"], low).get(policy, {}) for side in (replay, online))
        out["forgetting"].append({"policy": policy, "budget_pct": low, **gap(list(r.values()), list(o.values()))
                                  .as_dict()})
    return out


def _n(v: float) -> str:
    return format_number(v, 2)


def _sentence(numbers: dict[str, Any], steps: int) -> str:
    eff = numbers["label_efficiency"]
    grid = numbers["grid"]
    agree = sum(r["verdict"] == "agrees" for r in grid)
    top = grid[-1]
    parts = [
        f"Online ({eff['online']['seeds']} seeds) against the replay ({eff['replay']['seeds']} seeds), the same "
        f"policies and budgets of this {steps}-step log. Label efficiency: online, success after n random labels "
        f"reaches {_n(eff['online']['plateau'])} at n = {top['labels']} (replay {_n(eff['replay']['plateau'])}); "
        f"n95 online {format_interval(eff['online']['n95'], *eff['online']['n95_ci'], digits=0)} labels, replay "
        f"{format_interval(eff['replay']['n95'], *eff['replay']['n95_ci'], digits=0)}; on the grid the replay "
        f"agrees with online at {agree} of {len(grid)} label counts ("
        + "; ".join(f"{r['labels']} labels {format_interval(r['diff'], r['low'], r['high'], digits=2, signed=True)}"
                    f" {r['verdict']}" for r in grid) + ")"]
    head = []
    for h in numbers["headroom"]:
        on, re = h["online"], h["replay"]
        same = "the same verdict" if on["verdict"] == re["verdict"] else "a different verdict"
        head.append(f"{h['policy']} − {BASELINE} at {h['budget_pct']:g} %: online "
                    f"{format_interval(on['diff'], on['low'], on['high'], digits=2, signed=True)} ({on['verdict']}), "
                    f"replay {format_interval(re['diff'], re['low'], re['high'], digits=2, signed=True)} "
                    f"({re['verdict']}): {same}")
    parts.append("Placement headroom (causal policies only; hindsight cannot run online): " + "; ".join(head))
    fg = numbers["forgetting"]
    parts.append(f"Forgetting at {fg[0]['budget_pct']:g} % (drop from the best evaluation to the last; online runs "
                 f"evaluate {numbers['evaluations']['online']} times, replay cells "
                 f"{numbers['evaluations']['replay']}, so a drop is not the same statistic on both sides): "
                 + "; ".join(f"{r['policy']} online {_n(r['online'])}, replay {_n(r['replay'])}" for r in fg))
    return ". ".join(parts) + ". Replay numbers are estimates of online runs, not online runs."


def _chart(online: dict[str, list[dict[str, Any]]], replay: dict[str, list[dict[str, Any]]], steps: int,
           grid: tuple[float, ...]) -> alt.LayerChart:
    records = [{"side": name, "labels": round(r["budget_pct"] / 100 * steps), "success": r["success_rate"]}
               for name, side in (("online", online), ("replay (estimate)", replay)) for r in side["rows"]
               if (r["policy"], r["budget_pct"]) in {("no_oracle", 0.0), *(("random", b) for b in grid)}]
    frame = pl.DataFrame(records)
    base = alt.Chart(frame).encode(x=alt.X("labels:Q", scale=alt.Scale(type="symlog"),
                                           title="oracle labels placed at random (symlog)"), color="side:N")
    return alt.layer(
        base.mark_errorband(extent="ci").encode(y=alt.Y("success:Q", title="held-out success")),
        base.mark_line(point=True).encode(y=alt.Y("mean(success):Q", scale=alt.Scale(domain=[0, 1]))),
    ).properties(width=520, height=260, title="Label efficiency, online and in the replay")


def counterparts_finding(log: ReplayLog, folder: Path, requested: Sequence[float], seeds: tuple[int, ...],
                         replay: dict[str, list[dict[str, Any]]], pool: TaskPool,
                         progress: Callable[[str, int, int], None] | None = None) -> Finding:
    """Run (or resume) the online runs and set each replay finding's numbers beside their online counterparts.
    ``replay``: the replay cells of :func:`designs` (``rows``, ``curves``, ``queries`` as the frontier tables)."""
    runs = plan_runs(log, folder, requested, seeds)
    run_online(runs, pool, lambda d, t, _r: progress("online counterparts", d, t) if progress else None)
    online = online_side(runs)
    grid = list(online_grid(requested))
    numbers = compare(online, replay, log.steps, requested)
    numbers["label_efficiency"] = {}
    for name, side in (("online", online), ("replay", replay)):
        eff, _ = label_efficiency(side["rows"], log.steps, grid, tuple(requested))
        numbers["label_efficiency"][name] = eff.numbers
        numbers[f"forgetting_{name}"] = forgetting(side["curves"], side["queries"], log.steps, min(requested)).numbers
    numbers["evaluations"] = {name: max((len(v) for v in _by_cell(side["curves"]).values()), default=0)
                              for name, side in (("online", online), ("replay", replay))}
    return Finding("online_counterparts", "1–6 online: the replay findings measured again online",
                   _sentence(numbers, log.steps), _chart(online, replay, log.steps, tuple(grid)), numbers)


def _by_cell(curves: list[dict[str, Any]]) -> dict[tuple[str, float, int], list[tuple[int, float]]]:
    """(policy, budget, seed) -> its evaluations as (step, success)."""
    out: dict[tuple[str, float, int], list[tuple[int, float]]] = {}
    for c in curves:
        out.setdefault((c["policy"], c["budget_pct"], c["seed"]), []).append((c["step"], c["success_rate"]))
    return out
