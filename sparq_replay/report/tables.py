"""Table 1 in the paper's format, as rows of cells that render as a rich table (terminal), Markdown (a paper
or an issue), CSV or JSON (numbers in full, for a script). One set of rows feeds every format, so the formats
cannot disagree."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, TypeVar

import pyarrow as pa
from rich.console import Group
from rich.table import Table

from sparq_replay.errors import InputError
from sparq_replay.online.verdicts import PairVerdict
from sparq_replay.report.notes import SUCCESS_INTERVAL_NOTE, diagnostic_column, frontier_note
from sparq_replay.report.sources import Source
from sparq_replay.stats.designs import Design
from sparq_replay.stats.intervals import MIN_SEEDS_FOR_CI, format_interval, format_number
from sparq_replay.stats.outcomes import Outcome

V = TypeVar("V")


class OutputFormat(StrEnum):
    """How a command prints its tables."""

    TABLE = "table"
    MARKDOWN = "markdown"
    CSV = "csv"
    JSON = "json"


FORMATS = tuple(f.value for f in OutputFormat)

OURS_NOTE = f"Ours: mean [95 % interval] over seeds ({SUCCESS_INTERVAL_NOTE[:1].lower()}{SUCCESS_INTERVAL_NOTE[1:-1]})"


def _ci(row: dict[str, Any], metric: str, digits: int) -> str:
    return format_interval(row[metric], row[f"{metric}_ci_low"], row[f"{metric}_ci_high"], digits)


@dataclass(frozen=True)
class Block:
    """One table: a title, its column names, its rows of text cells and the raw records behind them."""

    title: str
    columns: tuple[str, ...]
    cells: list[list[str]]
    records: list[dict[str, Any]]


@dataclass(frozen=True)
class Tables:
    """Blocks and a closing note."""

    blocks: list[Block]
    note: str

    def render(self, fmt: str) -> Any:
        """A rich renderable for 'table'; text for 'markdown', 'csv' (the records) and 'json' (the records)."""
        if fmt == "table":
            out = []
            for b in self.blocks:
                t = Table(title=b.title, title_justify="left")
                for i, col in enumerate(b.columns):
                    t.add_column(col, justify="left" if i == 0 else "right")
                for row in b.cells:
                    t.add_row(*row)
                out.append(t)
            return Group(*out, self.note)
        if fmt == "markdown":
            parts = []
            for b in self.blocks:
                parts += [f"**{b.title}**\n", "| " + " | ".join(b.columns) + " |",
                          "|" + "|".join("---" for _ in b.columns) + "|",
                          *("| " + " | ".join(row) + " |" for row in b.cells), ""]
            return "\n".join([*parts, self.note, ""])
        records = [{"table": b.title, **r} for b in self.blocks for r in b.records]
        if fmt == "json":
            return json.dumps(records, indent=1, default=_json_number) + "\n"
        if fmt == "csv":
            buf = io.StringIO()
            names = list(dict.fromkeys(k for r in records for k in r))
            writer = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
            writer.writeheader()
            writer.writerows(records)
            return buf.getvalue()
        raise InputError(f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def _json_number(v: Any) -> Any:
    return str(v)


def clean_record(r: Mapping[str, V]) -> dict[str, V | None]:
    """A record for CSV/JSON: NaN as null."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()}


def _bias(r: dict[str, Any]) -> str:
    """The validated bias of a row: '+0.080 [+0.020, +0.140] (10 seeds)', or '-' where not validated."""
    if r.get("validated_bias") is None:
        return "-"
    return (format_interval(r["validated_bias"], r["validated_bias_ci_low"], r["validated_bias_ci_high"], signed=True)
            + f" ({r['validated_seeds']} seeds)")


FRONTIER_COLUMNS = ("Method", "Success Rate [95% CI]", "Budget % (steps)", "Budget % (per ep.)", "Cost-Adj. Return",
                    "Queries / Success", "Final Dist (m)", "Pareto")


def frontier_tables(summary: pa.Table, source: Source = Source.REPLAY) -> Tables:
    """One Table 1 block per budget (budget-free policies, e.g. no_oracle, in every block). ``source``: 'replay'
    (a frontier's cells), 'online' (a sequential online frontier's runs, whose success intervals are
    anytime-valid) or 'online-fixed' (a fixed design's runs)."""
    source = Source(source)
    rows = summary.to_pylist()
    free = [r for r in rows if r["budget_pct"] == 0]
    budgets = sorted({r["budget_pct"] for r in rows if r["budget_pct"] > 0})
    validated = "validated_bias" in summary.column_names
    columns = (*FRONTIER_COLUMNS, *((diagnostic_column(rows)[0],) if source is Source.REPLAY else ()),
               *(("Replay bias (validated)",) if validated else ()))
    blocks = []
    for b in budgets:
        chosen = [*free, *sorted((r for r in rows if r["budget_pct"] == b), key=lambda r: r["policy"])]
        blocks.append(Block(f"budget {b:g} % of steps", columns, [_frontier_row(r, source, validated) for r in chosen],
                            [clean_record({**r, "block_budget_pct": b}) for r in chosen]))
    return Tables(blocks, frontier_note(rows, source, validated))


def _frontier_row(r: dict[str, Any], source: Source, validated: bool) -> list[str]:
    """One policy's row of a Table 1 block."""
    name = r["policy"] if r["causal"] else f"{r['policy']} (not online)"
    return [name, _ci(r, "success_rate", 3), format_number(r["budget_pct_steps"], 1),
            format_number(r["budget_pct_episode"], 1), format_number(r["cost_adj_return"], 1),
            format_number(r["queries_per_success"], 2),
            f"{format_number(r['final_dist_median'], 3)} ± {format_number(r['final_dist_mad'], 3)}",
            "*" if r["pareto"] else "",
            *([format_number(r.get(diagnostic_column([r])[1]), 2)] if source is Source.REPLAY else []),
            *([_bias(r)] if validated else [])]


PAPER_COLUMNS = ("Method", "Success Rate", "paper", "Budget % (per ep.)", "paper", "Cost-Adj. Return", "paper",
                 "Queries / Success", "paper", "Final Dist (m)", "paper", "seeds")
#: The columns of our own numbers (the paper's, the ones after each of these, are dropped by ``paper=False``).
OURS = (0, 1, 3, 5, 7, 9, 11)


def _same_in_every_seed(r: dict[str, Any], metric: str) -> bool:
    lo, hi = r.get(f"{metric}_ci_low"), r.get(f"{metric}_ci_high")
    return r.get("seeds", 0) > 1 and lo is not None and lo == hi


def _paper_note(paper: bool, source: Source, seeds: int, rliable: bool) -> str:
    """What Table 1's numbers are: the paper's setting beside ours, where a replay's columns come from, the seeds,
    and rliable's columns."""
    from sparq_replay.stats.intervals import BASELINE

    note = (f"{OURS_NOTE}; Budget % = queries per episode / 5; Cost-Adj. Return per 100 training episodes (scale "
            "differs from the paper's).")
    if paper:
        note = "Paper: 50,000 steps, one seed, mean ± std. " + note
    if source is Source.REPLAY:
        note += (" Replay cells: success is each cell's own learner on held-out cubes (a replay estimate, not an "
                 "online run); Budget %, Cost-Adj. Return and Queries / Success come from the logged stream with the "
                 "cell's queried steps, so they vary by seed only through the queries ('every seed': the same in "
                 "all).")
    if seeds < MIN_SEEDS_FOR_CI:
        note += f" {seeds} seed(s): intervals over fewer than {MIN_SEEDS_FOR_CI} seeds are wide."
    if rliable:
        note += (f" IQM: rliable's interquartile mean of final success; P(> {BASELINE}): rliable's probability that "
                 f"a run of the policy ends above a run of {BASELINE} (ties half); both with stratified-bootstrap "
                 "95 % intervals over the same seeds.")
    return note


def paper_table(summary: pa.Table, title: str, paper: bool = True, source: Source = Source.ONLINE) -> Tables:
    """Our Table 1 (mean [95 % CI] over seeds) beside the paper's published numbers (``paper``). ``source``:
    'online' (runs) or 'replay' (a frontier's cells, whose training-stream columns come from the log)."""
    from sparq_replay.report.paper import COLUMNS, PUBLISHED
    from sparq_replay.stats.intervals import BASELINE

    cells, records = [], []
    rliable = "success_iqm" in summary.column_names
    for r in summary.to_pylist():
        label = r.get("label") or r["policy"]
        pub = PUBLISHED.get(r["policy"])
        p = [f"{pub[0]:.3f}", f"{pub[1]:.1f}%", f"{pub[2]:.1f}", f"{pub[3]:.2f}", f"{pub[4]:.3f}"] if pub else ["-"] * 5
        ret = format_number(r["cost_adj_return"], 1)
        if _same_in_every_seed(r, "cost_adj_return"):
            ret += " (every seed)"
        row = [label, _ci(r, "success_rate", 3), p[0], format_number(r["budget_pct_episode"], 1) + "%", p[1], ret,
               p[2], format_number(r["queries_per_success"], 2), p[3],
               f"{format_number(r['final_dist_median'], 3)} ± {format_number(r['final_dist_mad'], 3)}", p[4],
               str(r["seeds"])]
        row = row if paper else [row[i] for i in OURS]
        if rliable:
            row += [_ci(r, "success_iqm", 3),
                    "-" if r["policy"] == BASELINE else _ci(r, "p_beats_baseline", 2)]
        cells.append(row)
        records.append(clean_record({"label": label, **r, **{f"paper_{c}": (pub[i] if pub else None)
                                                       for i, c in enumerate(COLUMNS)}}))
    seeds = min((r["seeds"] for r in summary.to_pylist()), default=0)
    note = _paper_note(paper, Source(source), seeds, rliable)
    columns = PAPER_COLUMNS if paper else tuple(PAPER_COLUMNS[i] for i in OURS)
    if rliable:
        columns = (*columns, "IQM (rliable)", f"P(> {BASELINE})")
    return Tables([Block(title, columns, cells, records)], note)


def online_table(runs_root: Any, campaign: str | None = None, paper: bool = True) -> Tables:
    """Table 1 from the complete online runs of one cohort under ``runs_root`` (runs that differ in policy and
    seed only, :mod:`~sparq_replay.report.cohorts`)."""
    from sparq_replay.db import connect
    from sparq_replay.report.cohorts import choose
    from sparq_replay.report.paper import online_runs, summarise_online

    cohort = choose(runs_root, campaign)
    rows = online_runs(connect(runs_root), cohort.run_ids)
    if not rows:
        raise InputError(f"the runs of {cohort.label} in {runs_root} have no evaluations")
    return paper_table(summarise_online(rows), f"Table 1 from online runs in {runs_root}: {cohort.label}", paper)


def frontier_table(folder: Any, paper: bool = True) -> Tables:
    """Table 1 from a frontier's cells, one row per (policy, budget): replay cells, or an online frontier's runs
    (its summary says ``source`` 'online')."""
    from sparq_replay.report.paper import frontier_for_table

    summary = frontier_for_table(folder)
    if "source" in summary.column_names and set(summary.column("source").to_pylist()) == {"online"}:
        tables = paper_table(summary, f"Table 1 from an online frontier's runs: {folder}", paper, source=Source.ONLINE)
        designs = summary.column("design").to_pylist() if "design" in summary.column_names else ["anytime"]
        if any(Design.read(d).seeds_added_while_looking for d in designs):
            tables = Tables(tables.blocks, tables.note.replace(
                OURS_NOTE, "Ours: mean [95 % CI] over seeds, anytime-valid for success "
                "(the seeds were added while looking)"))
        return tables
    return paper_table(summary, f"Table 1 from replay cells: {folder}", paper, source=Source.REPLAY)


def runs_table(summaries: list[Any], title: str) -> Tables:
    """One row per run (:class:`~sparq_replay.report.summary.RunSummary`): status, steps, training and held-out success,
    queries."""
    columns = ("run", "status", "steps", "train success", "held-out success", "queries")
    cells = [[s.run_id, s.status, f"{s.steps_done}/{s.steps_target}", format_number(s.train_success),
              format_number(s.eval_success), str(s.queries)] for s in summaries]
    records = [clean_record(dict(vars(s))) for s in summaries]
    return Tables([Block(title, columns, cells, records)], "")


def tasks_table(entries: list[Any]) -> Tables:
    """One row per task a campaign can name (:class:`~sparq_replay.sim.tasks.TaskEntry`)."""
    columns = ("task", "what it is", "from", "chain replay")
    cells = [[e.name, e.summary, e.source, "yes" if e.attempt_model else "no (replay it logged)"] for e in entries]
    return Tables([Block("tasks", columns, cells, [dict(vars(e)) for e in entries])],
                  "A campaign names its task in its env table (`task = \"cube\"`), or collect takes --task; a task "
                  "of your own is a module:Class path or an entry point of the group sparq_replay.tasks "
                  "(docs/task.md).")


def validation_tables(comparison: list[dict[str, Any]], ranks: list[dict[str, Any]]) -> Tables:
    """``validate``'s terminal table (final outcome; replay - online paired by seed) and its rank lines."""
    columns = ("replay", "cubes", "policy", "budget %", "online [95% CI]", "replay [95% CI]", "difference [95% CI]",
               "verdict", "seeds")
    rows = [r for r in comparison if r["outcome"] == Outcome.FINAL]
    cells = [[r["replay"], r["cubes"], r["policy"], f"{r['budget_pct']:g}",
              format_interval(r["online"], r["online_ci_low"], r["online_ci_high"]),
              format_interval(r["replay_mean"], r["replay_ci_low"], r["replay_ci_high"]),
              format_interval(r["diff"], r["diff_ci_low"], r["diff_ci_high"], signed=True), r["verdict"],
              str(r["paired_seeds"])] for r in rows]
    note = "\n".join(f"{r['replay']}, {r['cubes']} cubes, {r['budget_pct']:g} %: Kendall tau "
                     f"{format_number(r['kendall_tau'], 2, signed=True)}; online {r['order_online']}; replay "
                     f"{r['order_replay']}" for r in ranks if r["outcome"] == Outcome.FINAL)
    return Tables([Block("replay against online runs (final held-out success; replay - online paired by seed)",
                         columns, cells, [clean_record(r) for r in rows])], note)


def ceiling_tables(results: list[Any]) -> Tables:
    """``ceiling``'s table: per budget, random and the searched placement re-measured (non-causal)."""
    columns = ("budget %", "labels", "random", "best - random", "final mean - random", "search best", "cells", "seeds")
    cells = [[f"{r.budget_pct:g}", str(r.labels), format_interval(*r.random),
              format_interval(*r.best_minus_random, signed=True), format_interval(*r.mean_minus_random, signed=True),
              format_number(r.search_best, 2), str(r.cells), str(r.seeds)] for r in results]
    records = [clean_record({"budget_pct": r.budget_pct, "labels": r.labels, "random": r.random[0],
                       "best_minus_random": r.best_minus_random[0], "mean_minus_random": r.mean_minus_random[0],
                       "search_best": r.search_best, "cells": r.cells, "seeds": r.seeds}) for r in results]
    note = ("Replay cells (estimates of online runs, not online runs), measured again on fresh SAC seeds.\n"
            + "\n".join(r.sentence() for r in results))
    return Tables([Block("searched placement ceiling (non-causal), in the replay", columns, cells, records)], note)


def online_frontier_tables(result: Any, plan: Any) -> Tables:
    """The online frontier's verdicts: per budget and policy, the paired difference with random over the seeds it
    took, the design's interval, the verdict, and what the frontier cost against a fixed-seed design; with a
    screen, the replay's own difference and whether it held the pair at its first seeds. Then its Table 1 blocks
    (:func:`frontier_tables` of the online cells)."""
    verdicts: list[PairVerdict] = result.verdicts
    screened = any(v.screen is not None for v in verdicts)
    exploratory = any(v.exploratory_verdict for v in verdicts)
    design = Design.read(result.design)
    columns = ("budget %", "policy", f"minus random [{design.interval_words} 95% CI]", "verdict", "seeds", "runs",
               *(("replay: minus random", "screened") if screened else ()),
               *((f"exploratory: fixed-n t of the same {plan.max_seeds} seeds",) if exploratory else ()))
    cells = []
    for v in verdicts:
        row = [f"{v.budget_pct:g}", v.policy, format_interval(v.diff, v.diff_low, v.diff_high, signed=True),
               v.verdict, str(v.seeds), str(v.runs)]
        if screened and v.screen is not None:
            row += [f"{format_number(v.screen.replay_diff, 3, signed=True)} ({v.screen.replay_verdict})",
                    "yes" if v.screened else ""]
        if exploratory:
            row += [f"{format_interval(v.diff, v.exploratory_low, v.exploratory_high, signed=True)} "
                    f"{v.exploratory_verdict}" if v.exploratory_verdict else ""]
        cells.append(row)
    block = Block(f"online frontier of {plan.log_run_id} ({plan.cubes} cubes)", columns, cells,
                  [clean_record(v.to_row()) for v in verdicts])
    table1 = frontier_tables(result.summary, source=Source.of_design(design))
    return Tables([block, *table1.blocks], _online_note(result, plan, design, exploratory) + "\n" + table1.note)


def _online_note(result: Any, plan: Any, design: Design, exploratory: bool) -> str:
    """What the online frontier's verdicts rest on: its design and cost, and the pairs left open, held or
    flagged."""
    verdicts: list[PairVerdict] = result.verdicts
    undecided = [v.label() for v in verdicts if v.open]
    held = [v.label() for v in verdicts if v.screened]
    collapsed = [v.label() for v in verdicts if v.collapses]
    note = f"Online runs, not replay estimates; outcome: {Outcome(plan.outcome).words}. "
    if design is Design.GROUP:
        note += (f"A group-sequential design: looks at {', '.join(map(str, plan.planned_looks()))} seeds, "
                 f"{'O' + chr(39) + 'Brien-Fleming' if plan.spending == 'obf' else 'Pocock'}-type alpha spending; "
                 f"{result.runs_spent} runs in {result.rounds} look(s), against {result.fixed_cost(plan)} for a "
                 f"fixed design of {plan.max_seeds} seeds a cell. Each pair's repeated 95 % intervals hold at all "
                 "its looks at once, so a verdict read at any look keeps its 95 %. ")
    elif design is Design.ANYTIME:
        note += (f"{result.runs_spent} runs in {result.rounds} round(s), against {result.fixed_cost(plan)} for a "
                 f"fixed design of {plan.max_seeds} seeds a cell. Intervals are anytime-valid (valid although seeds "
                 "were added while looking), each at 95 % on its own. "
                 + ("The last column is exploratory: a fixed-n reading chosen after looking, not a result. "
                    if exploratory else ""))
    else:
        note += (f"A fixed design, {plan.max_seeds} seeds a cell chosen before any run ({result.runs_spent} runs); "
                 "fixed-n 95 % t intervals, each on its own. ")
    note += (f"Still undecided at their last look: {', '.join(undecided)}." if undecided else
             "Every verdict is decided.")
    note += (f" Held at {plan.planned_looks()[0]} seeds by the replay's screen (the replay called them worse than "
             f"random): {', '.join(held)}." if held else "")
    note += (f" A run far from the rest (beyond 5 robust sd) in {', '.join(collapsed)}: the normal model's "
             "calibration may not cover such tails; --design anytime holds there." if collapsed else "")
    return note


def planner_tables(plan: Any, forecasts: list[tuple[str, Any]]) -> Tables:
    """What a design will cost (``frontier --online --plan``, and before every online frontier): per assumption,
    each pair's chance to be decided by its last look and expected seeds, then the runs and core-hours."""
    columns = ("assumed", "budget %", "policy", "decided by the last look", "expected seeds", "max seeds")
    cells, records = [], []
    for label, f in forecasts:
        for p in f.pairs:
            cells.append([label, f"{p['budget_pct']:g}", p["policy"], f"{100 * p['decided_share']:.0f} %",
                          format_number(p["expected_seeds"], 1), str(p["max_seeds"])])
            records.append(clean_record({"assumed": label, **p}))
    totals = "; ".join(f"{label}: {f.expected_runs:.0f} runs expected ({f.expected_core_hours:.1f} core-hours), "
                       f"{f.max_runs} at most ({f.max_core_hours:.1f})" for label, f in forecasts)
    seconds = forecasts[0][1].seconds_per_run if forecasts else float("nan")
    note = (f"Forecast by simulating the design (normal paired differences; {seconds:.0f} s a run measured here). "
            f"{totals}.")
    return Tables([Block(f"plan: {plan.design} design, looks at {', '.join(map(str, plan.planned_looks()))} seeds",
                         columns, cells, records)], note)


def follow_up_note(verdicts: list[PairVerdict], needs: dict[tuple[str, float], list[int]]) -> str:
    """For each pair left undecided: the seeds a new fixed-n study would need to decide it with 80 / 90 %."""
    lines = []
    for v in verdicts:
        if v.pair in needs:
            n80, n90 = needs[v.pair]
            words = [f"{n} seeds" if n <= 400 else "more than 400 seeds" for n in (n80, n90)]
            lines.append(f"{v.label()}: undecided after {v.seeds} seeds "
                         f"({format_number(v.diff, 3, signed=True)}, sd {format_number(v.diff_sd, 3)}); a "
                         f"new fixed-n study would decide it with 80 % probability at {words[0]}, 90 % at {words[1]}, "
                         "if the difference and spread are what these seeds show.")
    return "\n".join(lines)
