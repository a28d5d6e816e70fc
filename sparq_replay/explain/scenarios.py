"""Counter-scenarios: task variants that each break one condition behind Random's parity, run at small scale.

(a) a rare hard region, (b) a shift mid-training, (c) no distance shaping, (d) a noisy teacher; each is a
campaign config in ``campaigns/`` and an option of the env or oracle. For each: collect a ``no_oracle`` log,
replay random, sparq and hindsight at a small budget, and say whether Random's parity survives.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import altair as alt
import polars as pl

from sparq_replay.config import load_campaign
from sparq_replay.explain.verdicts import parity_broken
from sparq_replay.online.collect import CollectOptions, collect_run
from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_unfinished
from sparq_replay.replay.runner import CellRunner
from sparq_replay.replay.stream import ReplayLog, load_replay_log
from sparq_replay.report.writer import Finding
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import judge, mean_ci

SCENARIOS = {
    "a": ("hard region", "scenario_a_hard_region.toml"),
    "b": ("mid-training shift", "scenario_b_shift.toml"),
    "c": ("no shaping", "scenario_c_sparse.toml"),
    "d": ("noisy oracle", "scenario_d_noisy_oracle.toml"),
}
POLICIES = ("no_oracle", "random", "sparq", "hindsight")


def campaigns_dir() -> Path:
    """The campaign configs: the source tree's ``campaigns/`` or, in an installed wheel, the packaged copy."""
    source = Path(__file__).resolve().parents[2] / "campaigns"
    if source.is_dir():
        return source
    return Path(str(resources.files("sparq_replay") / "campaigns"))


@dataclass(frozen=True)
class Variant:
    """A variant of the task: its campaign, the key its folders are named by, its log's seed and the budget its
    cells replay."""

    config: Any
    key: str
    log_seed: int
    budget_pct: float


def variant_cells(variant: Variant, out: Path, seeds: tuple[int, ...], runner: CellRunner, eval_episodes: int,
                  label: str, progress: Any = None) -> tuple[Path, ReplayLog, dict[str, dict[int, float]]]:
    """A task variant's ``no_oracle`` log (collected under ``out/runs``, or reused) and the cells of
    :data:`POLICIES` at its budget (in ``out/cells-<key>``, resumable): the log's folder, the log, and each
    policy's held-out success by seed."""
    v = variant
    manifest = collect_run(out / "runs", v.config, "no_oracle", v.log_seed, CollectOptions(resume=True))
    log_dir = out / "runs" / manifest.run_id
    log = load_replay_log(log_dir)
    plan = FrontierPlan(str(log_dir.resolve()), (v.budget_pct,), POLICIES, seeds, 1, eval_episodes)
    store = FrontierStore(out / f"cells-{v.key}", plan, log, record=True)
    run_unfinished(store, runner, lambda d, t, s: progress(label, d, t) if progress else None)
    rows = store.load("frontier").to_pylist()
    return log_dir, log, {p: {r["seed"]: r["success_rate"] for r in rows if r["policy"] == p} for p in POLICIES}


def run_scenario(key: str, out: Path, seeds: tuple[int, ...], budget_pct: float, runner: CellRunner,
                 eval_episodes: int, progress: Any = None) -> JsonObject:
    """Collect (or reuse) the scenario's log and its cells; per policy, the seed-mean held-out success."""
    name, file = SCENARIOS[key]
    variant = Variant(load_campaign(campaigns_dir() / file), key, seeds[0], budget_pct)
    _, log, by = variant_cells(variant, out, seeds, runner, eval_episodes, f"scenario {key}", progress)
    diff = lambda p: mean_ci([by[p][s] - by["random"][s] for s in by["random"] if s in by[p]])  # noqa: E731
    return {"key": key, "name": name, "steps": log.steps, "budget": budget_pct,
            "success": {p: mean_ci(list(v.values())) for p, v in by.items()},
            "hindsight_minus_random": diff("hindsight"), "sparq_minus_random": diff("sparq")}


def scenario_finding(opts: Any, runner: CellRunner, progress: Any = None) -> Finding:
    """One sentence per scenario: does Random's parity with SPARQ and hindsight survive?"""
    results = [run_scenario(k, opts.out / "scenarios", tuple(opts.seeds[:2]), opts.scenario_budget, runner,
                            opts.eval_episodes, progress) for k in opts.scenarios]
    parts, rows = [], []
    for r in results:
        sparq, hindsight = judge(*r["sparq_minus_random"]), judge(*r["hindsight_minus_random"])
        verdict = "breaks" if parity_broken({"sparq": sparq}) else "survives"
        parts.append(f"({r['key']}) {r['name']}: random {r['success']['random'][0]:.2f}, sparq "
                     f"{r['success']['sparq'][0]:.2f}, hindsight {r['success']['hindsight'][0]:.2f}, no_oracle "
                     f"{r['success']['no_oracle'][0]:.2f} -- parity {verdict}: {sparq.text('sparq', 'random')}; "
                     f"{hindsight.text('hindsight', 'random')}")
        rows += [{"scenario": f"({r['key']}) {r['name']}", "policy": p, "success": v[0]}
                 for p, v in r["success"].items()]
    sentence = (f"At {opts.scenario_budget:g} % of each scenario's log ({results[0]['steps']} steps, "
                f"{min(2, len(opts.seeds))} seeds): " + "; ".join(parts) + ".")
    chart = alt.Chart(pl.DataFrame(rows)).mark_bar().encode(
        x=alt.X("policy:N", title=None), y=alt.Y("success:Q", scale=alt.Scale(domain=[0, 1])), color="policy:N",
        column=alt.Column("scenario:N", title=None)).properties(width=120, height=200, title="Counter-scenarios")
    return Finding("scenarios", "7. Counter-scenarios", sentence, chart, {"results": results})
