"""The study's tables for the terminal, Markdown, CSV and JSON, and the cost it prints before it starts."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from sparq_replay.online.runs import finished, reusable_home
from sparq_replay.replay.cell_store import CELLS, CellStore
from sparq_replay.replay.stream import ReplayLog
from sparq_replay.report.tables import Block, Tables, clean_record
from sparq_replay.stats.intervals import format_interval, format_number
from sparq_replay.tune.confirm import references, runs_of
from sparq_replay.tune.measure import StudyOutcome
from sparq_replay.tune.plan import TunePlan
from sparq_replay.tune.screen import reference_cells, same_log_cells


def _iv(r: dict[str, Any], key: str, signed: bool = False) -> str:
    low, high = (f"{key}_low", f"{key}_high")
    mean = r.get(key if key + "_diff" not in r else key + "_diff")
    return format_interval(mean, r.get(low), r.get(high), 3, signed)


def _settings(text: str) -> str:
    """A candidate's settings as a short line: name=value, floats to 3 significant digits."""
    params = json.loads(text)
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()) or "-"


def _online_cell(r: dict[str, Any]) -> str:
    if not r["confirmed"]:
        return "-"
    if r.get("pruned_at") and not r.get("online_complete"):
        return f"pruned at rung {r['pruned_at']}"
    return format_interval(r.get("online"), r.get("online_low"), r.get("online_high"))


def _versus(r: dict[str, Any], name: str) -> str:
    if r.get(f"{name}_verdict") is None:
        return "-"
    return (f"{format_interval(r[f'{name}_diff'], r[f'{name}_low'], r[f'{name}_high'], 3, True)} "
            f"{r[f'{name}_verdict']}")


def tune_tables(outcome: StudyOutcome) -> Tables:
    """One row per candidate (confirmed first, best online first), then the screen's measurement."""
    found, rows = outcome.summary, outcome.rows
    order = sorted(rows, key=lambda r: (not r["confirmed"], -(r.get("online") or -1)
                                        if r.get("online") == r.get("online") else 1, -(r["replay"] or 0)))
    columns = ("candidate", "settings", "replay (estimate)", "online", "online − random", "online − paper")
    cells = [[r["label"], _settings(r["settings"]), format_interval(r["replay"], r["replay_low"], r["replay_high"]),
              _online_cell(r), _versus(r, "vs_random"), _versus(r, "vs_paper")] for r in order]
    plan = found["plan"]
    measured = _measured(outcome)
    best = outcome.best
    note = (f"{plan['policy']} at {plan['budget_pct']:g} %, outcome {plan['outcome']}, {plan['online_seeds']} online "
            f"seeds a candidate, replay {plan['replay_seeds']} seeds. " + "; ".join(measured) + ".")
    if best:
        note += (f" Best online: c{best['candidate']} ({_settings(best['settings'])}), chosen after looking (its verdict is "
                 "exploratory until new seeds confirm it).")
    return Tables([Block("tuning study: candidates", columns, cells, [clean_record(r) for r in order])], note)


def _measured(outcome: StudyOutcome) -> list[str]:
    """What the study measured, a clause each: the replay's rank correlation and what it says, the regrets, the
    halvings, the cost, the pruned candidates run to the end."""
    found = outcome.summary
    cost, rho = outcome.cost, outcome.rho
    measured = [f"Spearman rho (replay vs online) over {rho.n} candidates: " + format_interval(*rho, 2, True)]
    ranks = {"yes": "the replay ranks these candidates (the interval lies above 0)",
             "no": "the interval holds 0: on this log the replay's ranking is not told apart from none, so the screen "
                   "is not worth its cost here (--screen none)",
             "inverted": "the interval lies below 0: the replay ranks these candidates the wrong way round",
             "unmeasured": "too few candidates with both scores to measure it"}
    measured.append(ranks[found.get("screen_ranks", "unmeasured")])
    if "regret_top1" in found:
        measured.append(f"regret of the replay's top-1 pick: {format_number(found['regret_top1'], 3)}; of its "
                        f"top-{found['regret_k']}: {format_number(found['regret_topk'], 3)} (online success)")
    halving = found.get("online_only_halving")
    if halving:
        measured.append(f"an online-only successive halving over the same candidates picks c{halving['pick']} "
                        f"({format_number(halving['pick_online'], 3)}) for {halving['steps']:,} online steps "
                        f"(all to the end: {halving['steps_all_to_the_end']:,})")
    screened = found.get("screened_halving")
    if screened:
        measured.append(f"the screen's top-{screened['k']} then halving picks c{screened['pick']} "
                        f"({format_number(screened['pick_online'], 3)}, regret {format_number(screened['regret'], 3)}"
                        f" against the online-only pick's {format_number(screened['online_only_regret'], 3)}) for "
                        f"{screened['steps']:,} online steps: {screened['runs_saved']:+.1f} runs saved, "
                        f"{screened['core_hours_saved']:+.2f} core-hours with the replay cells counted")
    measured.append(f"cost: {cost['replay_cells']} replay cells ({cost['replay_core_seconds'] / 3600:.2f} core-hours), "
                    f"{cost['online_runs']} online runs, {cost['online_steps']:,} online steps "
                    f"({cost['online_core_seconds'] / 3600:.2f} core-hours); the pruner saved "
                    f"{cost['pruner_saved_steps']:,} of {cost['online_steps_unpruned']:,} steps")
    for c in found.get("pruned_checked", []):
        measured.append(f"pruned c{c['candidate']} (rung {c['pruned_at']}) run to the end: "
                        f"{format_number(c['online'], 3)}, {'would' if c['would_have_won'] else 'would not'} "
                        "have won")
    return measured


def ready_runs(plan: TunePlan, log: ReplayLog, folder: Path, reuse: Sequence[Path] = ()) -> int:
    """The references' online runs already complete with their settings, in the folder or in a ``--reuse`` folder
    (read only: ``--plan`` links nothing)."""
    return sum(finished(run) or reusable_home(run, folder, reuse) is not None
               for arm in references(plan) for run in runs_of(plan, log, folder, arm))


def cost_note(plan: TunePlan, log: ReplayLog, folder: Path, reuse: Sequence[Path] = ()) -> str:
    """What the study will run, before it starts: cells, runs, and times measured here where there are any."""
    cells = (plan.candidates + 2) * plan.replay_seeds if plan.screen.by_replay else 0
    runs = (plan.confirmed + 2) * plan.online_seeds
    store = CellStore(Path(folder)) if Path(folder, CELLS).is_dir() else None
    here = set(store.finished_ids()) if store else set()
    wanted = {s.cell_id for s in reference_cells(plan)} if cells else set()
    linkable = (wanted & {c for r in reuse for c in same_log_cells(Path(r), plan)}) - here
    reused = f", {len(linkable)} of the references' cells finished in --reuse" if linkable else ""
    per_cell, done = "", sorted(here)
    if store and done:
        seconds = [pq.read_table(store.path_of(c, "frontier"), columns=["wall_time"]).column(0)[0].as_py()
                   for c in done[:50]]
        per_cell = f", {sum(seconds) / len(seconds):.0f} core-s a cell measured in this folder"
    online = log.wall_seconds
    ready = ready_runs(plan, log, folder, reuse)
    screen = (f"{cells} replay cells ({plan.candidates} candidates + random and the paper's settings, "
              f"{plan.replay_seeds} seeds{per_cell}; {len(done)} done{reused})" if cells else
              f"no replay screen (--screen none: the first {plan.confirmed} candidates asked go online unscreened)")
    return (f"tune: {screen}, then up to {runs} online runs of "
            f"{log.steps:,} steps ({plan.confirmed} candidates + 2 references × {plan.online_seeds} seeds, "
            f"{ready} of the references' already complete here or in --reuse; the log's own run took {online:.0f} s, "
            "a sparse online run about that or less), fewer where the pruner stops a candidate.")
