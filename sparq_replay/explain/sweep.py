"""The explainer's boundary: a sweep over the conditions that should break Random's parity.

Each point is a task variant (a counter-scenario config with one value changed) and a budget. At each point a
``no_oracle`` log is collected (or reused: points that differ by budget only share it), then random, sparq,
uncertainty and hindsight are replayed on the same seeds, and the searched placement ceiling (``ceiling.py``, a
small search) is measured against random on those seeds. Every difference is judged by the one verdict rule
(``verdicts.py``); a point *breaks* Random's parity where a causal policy beats random by more than the margin
with an interval above zero.

Axes (``explain --sweep``):

* ``rarity``: the valuable region (a strip where the observation is 5 cm off) holds 15 %, 5 %, 2 % of cubes;
* ``budget``: 0.5 %, 1 %, 5 % (with the 15 % region; 2 % is the rarity axis' first point);
* ``shift``: the camera moves (observation shifted 4 cm) at episode 400 (about mid-training) or 600 (late);
* ``noise``: the teacher's answers carry noise σ = 0.1 with 15 % wrong answers, or σ = 0.3 with 40 %.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import altair as alt
import polars as pl

from sparq_replay.config import fields_of, load_campaign
from sparq_replay.explain.ceiling import CeilingPlan, CeilingSettings, search
from sparq_replay.explain.scenarios import Variant, campaigns_dir, variant_cells
from sparq_replay.explain.verdicts import parity_broken
from sparq_replay.replay.runner import CellRunner
from sparq_replay.report.writer import Finding
from sparq_replay.rows import JsonObject
from sparq_replay.stats.intervals import MARGIN, Verdict, judge, mean_ci

POLICIES = ("random", "sparq", "uncertainty", "hindsight")
#: Verdict colours, diverging: blues where the policy beats random, reds where it does worse, greys in between.
PALETTE = ["#08519c", "#6baed6", "#d9d9d9", "#f7f7f7", "#fc9272", "#cb181d", "#bcbddc"]
CAUSAL = ("sparq", "uncertainty")


@dataclass(frozen=True)
class SweepPoint:
    """One task variant at one budget."""

    axis: str
    label: str
    base: str
    """The counter-scenario config it changes."""
    log_name: str
    """The campaign name of its log (points that differ by budget only share one)."""
    budget_pct: float
    env: dict[str, Any] = field(default_factory=dict)
    oracle: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.log_name}-b{self.budget_pct:g}"


_A, _B, _D = "scenario_a_hard_region.toml", "scenario_b_shift.toml", "scenario_d_noisy_oracle.toml"
AXES: dict[str, tuple[SweepPoint, ...]] = {
    "rarity": tuple(SweepPoint("rarity", f"{round(100 * f)} % of cubes", _A, f"sweep-rare{round(100 * f)}", 2.0,
                               env={"hard_fraction": f}) for f in (0.15, 0.05, 0.02)),
    "budget": tuple(SweepPoint("budget", f"{b:g} %", _A, "sweep-rare15", b, env={"hard_fraction": 0.15})
                    for b in (0.5, 1.0, 5.0)),
    "shift": tuple(SweepPoint("shift", f"at episode {e}", _B, f"sweep-shift{e}", 2.0, env={"shift_episode": e})
                   for e in (400, 600)),
    "noise": tuple(SweepPoint("noise", f"σ {s:g}, {round(100 * m)} % wrong", _D, f"sweep-noise{round(100 * m)}", 2.0,
                              oracle={"noise_std": s, "mistake_rate": m}) for s, m in ((0.1, 0.15), (0.3, 0.4))),
}


def point_config(point: SweepPoint) -> Any:
    """The point's campaign: its base counter-scenario with the point's values."""
    base = load_campaign(campaigns_dir() / point.base)
    return dataclasses.replace(base, name=point.log_name, env=dataclasses.replace(base.env, **point.env),
                               oracle=dataclasses.replace(base.oracle, **point.oracle)).validate()


def run_point(point: SweepPoint, out: Path, seeds: tuple[int, ...], runner: CellRunner, eval_episodes: int,
              ceiling: CeilingSettings, progress: Any = None) -> JsonObject:
    """Collect (or reuse) the point's log, replay the policies and search its ceiling; the paired differences."""
    variant = Variant(point_config(point), point.key, 0, point.budget_pct)
    log_dir, log, by = variant_cells(variant, out, seeds, runner, eval_episodes, f"sweep {point.key}", progress)
    diffs = {p: mean_ci([by[p][s] - by["random"][s] for s in seeds]) for p in POLICIES if p != "random"}
    settings = dataclasses.replace(ceiling, eval_episodes=eval_episodes)
    found = search(CeilingPlan(log=str(log_dir.resolve()), budget_pct=point.budget_pct, search_seed=1000,
                               check_seeds=seeds, **fields_of(settings)), log, runner, out / f"ceiling-{point.key}")
    diffs["ceiling"] = found.best_minus_random
    return {"axis": point.axis, "label": point.label, "key": point.key, "budget": point.budget_pct,
            "steps": log.steps, "random": mean_ci(list(by["random"].values())), "diffs": diffs,
            "ceiling_cells": found.cells}


def sweep_finding(axes: tuple[str, ...], out: Path, seeds: tuple[int, ...], runner: CellRunner, eval_episodes: int,
                  ceiling: CeilingSettings, progress: Any = None) -> Finding:
    """The phase diagram: at each point, each policy's (and the ceiling's) difference from random, judged."""
    results = [run_point(p, out, seeds, runner, eval_episodes, ceiling, progress) for a in axes for p in AXES[a]]
    cells, broken, parts = [], [], []
    for r in results:
        verdicts: dict[str, Verdict] = {p: judge(*v) for p, v in r["diffs"].items()}
        r["verdicts"] = {p: v.kind for p, v in verdicts.items()}
        breaks = parity_broken({p: verdicts[p] for p in CAUSAL})
        r["breaks"] = breaks
        if breaks:
            broken.append(f"{r['axis']} {r['label']} ({', '.join(breaks)})")
        parts.append(f"{r['axis']} {r['label']} at {r['budget']:g} %: random {r['random'][0]:.2f}; "
                     + "; ".join(verdicts[p].text(p, "random") for p in ("sparq", "uncertainty", "hindsight", "ceiling")))
        for p, v in verdicts.items():
            cells.append({"axis": r["axis"], "point": r["label"], "vs random": f"{p} - random", "verdict": v.kind,
                          "difference": round(v.mean, 2)})
    causal = [r["diffs"][p][0] for r in results for p in CAUSAL]
    heads = [r["diffs"]["ceiling"][0] for r in results]
    if broken:
        head = f"Random's parity breaks at: {'; '.join(broken)}."
    else:
        head = (f"No point breaks Random's parity: at none does a causal policy beat random by more than {MARGIN:g} "
                f"with an interval above zero (causal minus random ranges {min(causal):+.2f} to {max(causal):+.2f}; "
                f"the searched, non-causal ceiling minus random {min(heads):+.2f} to {max(heads):+.2f}). Within these "
                "conditions, where labels go matters less than how many there are.")
    sentence = (f"{head} {len(results)} points, {len(seeds)} seeds each, logs of {results[0]['steps']} steps. "
                + " | ".join(parts) + ".")
    order = ["better by more than the margin", "better", "equivalent", "undecided", "worse",
             "worse by more than the margin", "too few seeds"]
    base = alt.Chart(pl.DataFrame(cells)).encode(x=alt.X("point:N", title=None, sort=None),
                                                 y=alt.Y("vs random:N", title=None))
    chart = alt.layer(
        base.mark_rect().encode(color=alt.Color("verdict:N", scale=alt.Scale(domain=order, range=PALETTE),
                                                title="verdict (policy - random)")),
        base.mark_text(fontSize=11).encode(text="difference:Q"),
    ).properties(width=220, height=140).facet(column=alt.Column("axis:N", title=None)).resolve_scale(x="independent") \
        .properties(title="Where Random's parity breaks (ceiling and hindsight are not achievable online)")
    return Finding("sweep", "8. The boundary of Random's parity", sentence, chart, {"points": results})
