"""Forgetting's suspected cause, tested online: scenario (e), the learner also observes the aim point.

The shaping potential Phi = -kappa * |last aim - cube| depends on the last aim point, which the paper's learner
does not observe: the same (observation, action) gets different shaped rewards after different earlier attempts,
so the reward is not a function of what the learner sees. Scenario (e) adds the aim point and the attempt index
to the observation (``EnvConfig.observe_aim``) and changes nothing else.

Forgetting is an online phenomenon the replay does not reproduce (finding 6), so both arms are online runs, the
same policies, budget and seeds in each, through the task pool (``validate``'s runs). Per run: the drop from its
best held-out evaluation to its last, and its steadier final success (the mean of its last ``LAST_K``
evaluations). Per arm: Random's parity (each policy minus random, paired by seed). Across arms: what the variant
does to each policy's drop and final success (paired by policy and seed). Every comparison goes through the
verdict rule.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import altair as alt
import numpy as np
import polars as pl

from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import CampaignConfig, load_campaign, safe_name
from sparq_replay.explain.verdicts import parity_broken
from sparq_replay.log.reader import open_run
from sparq_replay.online.runs import OnlineRun, run_online
from sparq_replay.querying.tuning import query_config_for
from sparq_replay.report.writer import Finding
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import MARGIN, Verdict, judge, mean_ci, paired

CAMPAIGN = "scenario_e_aim_observed.toml"
ARMS = ("paper", "aim observed")
POLICIES = ("no_oracle", "random", "always", "sparq")
LAST_K = 3


def arm_config(base: CampaignConfig, arm: str, policy: str, budget_pct: float, seed: int) -> CampaignConfig:
    """One online run's campaign: scenario (e)'s, the aim observed or not, the policy at the budget, fresh cubes
    of the seed, and a sparse log (ground truth, never replayed)."""
    env = dataclasses.replace(base.env, observe_aim=arm == "aim observed")
    return dataclasses.replace(
        base, name=f"{base.name}-{'aim' if env.observe_aim else 'paper'}", env=env, policies=(policy,), seeds=(seed,),
        query=query_config_for(base.query, budget_pct), cube_seed=-1,
        log=dataclasses.replace(base.log, dense=False)).validate()


def plan_runs(base: CampaignConfig, folder: Path, budget_pct: float, seeds: tuple[int, ...],
              policies: tuple[str, ...] = POLICIES) -> list[OnlineRun]:
    """Every online run of both arms, under ``folder/<arm>/b<budget>``."""
    return [OnlineRun(arm, p, budget_pct, s, Path(folder) / safe_name(arm.replace(" ", "-")) / safe_name(f"b{budget_pct:g}"),
                      arm_config(base, arm, p, budget_pct, s))
            for arm in ARMS for p in policies for s in seeds]


def run_measures(run: OnlineRun) -> JsonObject:
    """A finished run's evaluations, its last label's step, its drop (best minus last evaluation) and its steadier
    final success."""
    handle = open_run(run.run_dir, require_complete=True)
    evals = sorted((e["step"], e["success_rate"]) for e in handle.read("evals").to_pylist())
    steps = handle.read("steps").select(["step", "queried"]).to_pydict()
    labels = [s for s, q in zip(steps["step"], steps["queried"], strict=True) if q]
    values = [v for _, v in evals]
    return {"arm": run.arm, "policy": run.policy, "seed": run.seed, "evals": evals,
            "last_label": max(labels) if labels else -1, "labels": len(labels),
            "drop": max(values) - values[-1], "final": float(np.mean(values[-LAST_K:]))}


def _paired(by: dict[tuple[str, str, int], dict[str, Any]], key: str, a: tuple[str, str], b: tuple[str, str],
            seeds: tuple[int, ...]) -> Verdict:
    """Verdict on ``key`` of (arm, policy) ``a`` minus ``b``, paired by seed."""
    def side(arm_policy: tuple[str, str]) -> dict[int, float]:
        return {s: by[(*arm_policy, s)][key] for s in seeds if (*arm_policy, s) in by}

    return judge(*paired(side(a), side(b)).interval)


def measure(runs: list[OnlineRun], seeds: tuple[int, ...]) -> JsonObject:
    """The finding's numbers from finished runs."""
    by = {(m["arm"], m["policy"], m["seed"]): m for m in map(run_measures, runs)}
    policies = sorted({p for _, p, _ in by}, key=lambda p: POLICIES.index(p) if p in POLICIES else 99)
    out: dict[str, Any] = {"seeds": len(seeds), "arms": {}, "variant_minus_paper": {}}
    for arm in ARMS:
        rows = {}
        for p in policies:
            ms = [by[(arm, p, s)] for s in seeds if (arm, p, s) in by]
            rows[p] = {"final": list(mean_ci([m["final"] for m in ms])), "drop": list(mean_ci([m["drop"] for m in ms])),
                       "labels": float(np.mean([m["labels"] for m in ms])),
                       "last_label": float(np.mean([m["last_label"] for m in ms]))}
            if p != "random":
                v = _paired(by, "final", (arm, p), (arm, "random"), seeds)
                rows[p]["final_minus_random"] = [v.mean, v.low, v.high]
                rows[p]["parity"] = v.kind
        out["arms"][arm] = rows
    for p in policies:
        d, f = (_paired(by, k, ("aim observed", p), ("paper", p), seeds) for k in ("drop", "final"))
        out["variant_minus_paper"][p] = {"drop": [d.mean, d.low, d.high], "drop_verdict": d.kind,
                                         "final": [f.mean, f.low, f.high], "final_verdict": f.kind}
    out["curves"] = [{"arm": m["arm"], "policy": m["policy"], "seed": m["seed"], "step": s, "success": v}
                     for m in by.values() for s, v in m["evals"]]
    return out


def _sentence(numbers: dict[str, Any], budget_pct: float, steps: int) -> str:
    parts = []
    for p, v in numbers["variant_minus_paper"].items():
        d, f = judge(*v["drop"]), judge(*v["final"])
        paper, aim = numbers["arms"]["paper"][p], numbers["arms"]["aim observed"][p]
        parts.append(f"{p}: drop {paper['drop'][0]:.2f} -> {aim['drop'][0]:.2f} ("
                     + d.direction("larger with the aim observed", "smaller with the aim observed",
                                   f"within {MARGIN:g} either way", "not told apart") + f", {d.numbers}), final "
                     f"{paper['final'][0]:.2f} -> {aim['final'][0]:.2f} ({f.numbers})")
    parity = []
    for arm in ARMS:
        verdicts = {p: judge(*r["final_minus_random"]) for p, r in numbers["arms"][arm].items()
                    if "final_minus_random" in r and p != "no_oracle"}
        broken = parity_broken(verdicts)
        bits = [f"{p} {v.numbers}" for p, v in verdicts.items()]
        parity.append(f"{arm}: minus random, {', '.join(bits)} -- "
                      + (f"parity broken by {', '.join(broken)}" if broken else
                         f"parity kept (no policy beats random by more than {MARGIN:g})"))
    return (f"Online at {budget_pct:g} % of {steps} steps, {numbers['seeds']} seeds per arm, fresh cubes. What observing "
            "the aim point (the shaping's hidden reference) does to each policy's drop from its best evaluation to "
            "its last and to its final success (mean of the last 3 evaluations), variant minus paper paired by "
            "seed: " + "; ".join(parts) + ". Random's parity on final success: " + "; ".join(parity) + ".")


def stability_finding(base: CampaignConfig, folder: Path, budget_pct: float, seeds: tuple[int, ...], pool: TaskPool,
                      progress: Callable[[str, int, int], None] | None = None,
                      policies: tuple[str, ...] = POLICIES) -> Finding:
    """Run (or resume) both arms online and state what observing the aim point does."""
    runs = plan_runs(base, folder, budget_pct, seeds, policies)
    run_online(runs, pool, lambda d, t, _r: progress("scenario e (online)", d, t) if progress else None)
    numbers = measure(runs, seeds)
    chart = alt.Chart(pl.DataFrame(numbers["curves"])).mark_line(point=True).encode(
        x=alt.X("step:Q"), y=alt.Y("mean(success):Q", title="held-out success (mean over seeds)",
                                   scale=alt.Scale(domain=[0, 1])),
        color="policy:N", column=alt.Column("arm:N", title=None)).properties(
        width=260, height=220, title=f"Online, {budget_pct:g} % budget: the paper's observation vs the aim observed")
    return Finding("aim_observed", "7e. Forgetting's suspected cause: the aim point observed (online)",
                   _sentence(numbers, budget_pct, base.steps), chart, numbers)


def load_base(campaigns: Path) -> CampaignConfig:
    """Scenario (e)'s campaign (the quick setup at 3,000 steps)."""
    return load_campaign(Path(campaigns) / CAMPAIGN)
