"""The sentences under a front's tables: what its numbers rest on, which replay made them and how far to trust it,
the policies it left out, where a relabelled log's labels came from, and whether its seeds resolve it."""

from __future__ import annotations

from typing import Any

import pyarrow as pa

from sparq_replay.report.resolution import resolution_note
from sparq_replay.report.sources import Source
from sparq_replay.stats.intervals import MIN_SEEDS_FOR_CI

#: How a summary's success interval is made and how far it is measured to hold (``stats.proportion_interval``).
SUCCESS_INTERVAL_NOTE = ("Success intervals: a Wilson score interval over seeds (quasi-binomial), measured to cover at "
                         "0.945 or more for mean success in [0.1, 0.9], 0.92-0.94 at 0.95; the other columns' "
                         "intervals are Student's t.")
def diagnostic_column(rows: list[dict[str, Any]]) -> tuple[str, str]:
    """A replay table's trust column (its title, its summary field): a chain's share of attempts near the attempt
    model's grasp boundary, the logged replay's action gap."""
    chain = any(str(r.get("replay") or "").startswith("chain") for r in rows)
    return ("Near boundary", "boundary_share") if chain else ("Action gap", "action_gap")


CHAIN_ERROR_PAGE = "docs/results/chain.md"
LOGGED_ERROR_PAGE = "docs/results/fidelity.md"


def replay_sentence(replay: str | None) -> str:
    """The one sentence every replay number carries: which replay made it and where its measured error is."""
    if replay is None:
        return "Online runs."
    if str(replay).startswith("chain"):
        return (f"Replay `{replay}` (each cell its own episodes, attempts from the attempt model): estimates of a "
                f"replay, not online runs; its measured error against online runs: {CHAIN_ERROR_PAGE}.")
    return (f"Replay `{replay}` (the cells train on the log's trajectory): estimates of a replay, not online runs; "
            f"its measured error against online runs, larger than the chain's: {LOGGED_ERROR_PAGE}.")


def left_out_note(replay: str) -> str | None:
    """Under a chain, which registered policies the default list left out and how to see them."""
    from sparq_replay.replay.frontier import policies_for

    left = policies_for(replay, None)[1]  # type: ignore[arg-type]
    if not left:
        return None
    return (f"left out: {', '.join(left)} (not causal: a chain replay cannot place queries on the log's steps); "
            "--replay logged replays them")


def labels_note(cells: pa.Table) -> str | None:
    """Where a chain frontier's labels came from on a log relabelled from a person (None on any other log): the
    person's answers where a cell's state was one they saw, the teacher model measured from them elsewhere."""
    if "labels_from_teacher_model" not in cells.column_names or cells.column("labels_from_teacher_model").null_count \
            == len(cells):
        return None
    person = sum(v or 0 for v in cells.column("labels_from_person").to_pylist())
    model = sum(v or 0 for v in cells.column("labels_from_teacher_model").to_pylist())
    share = model / (person + model) if person + model else 0.0
    return (f"labels on this relabelled log, over the cells: {person:,} the person's (states they saw), {model:,} "
            f"the teacher model's ({100 * share:.0f} %: states they never saw, answered by the model measured from "
            "their answers)")


def frontier_note(rows: list[dict[str, Any]], source: Source, validated: bool) -> str:
    """What Table 1's numbers rest on: seeds per cell, the intervals, and (for a replay) what a replay is."""
    seeds = min((r["seeds"] for r in rows), default=0)
    most = max((r["seeds"] for r in rows), default=0)
    if source is Source.ONLINE:
        return (f"Online runs, {seeds} to {most} seeds per cell (seeds added where a verdict was undecided); "
                "success intervals are anytime-valid 95 % confidence sequences.")
    if source is Source.ONLINE_FIXED:
        spread = f"{seeds} seeds per cell" if seeds == most else f"{seeds} to {most} seeds per cell (at planned looks)"
        return (f"Online runs, {spread}; each cell's 95 % interval describes the cell, the verdicts above are judged "
                "on paired differences with the design's intervals.")
    note = (f"{seeds} seeds per cell: intervals over fewer than {MIN_SEEDS_FOR_CI} seeds are wide."
            if seeds < MIN_SEEDS_FOR_CI else f"{seeds} seeds per cell.")
    note += f" {SUCCESS_INTERVAL_NOTE}"
    resolved = resolution_note(rows)
    if resolved:
        note += f" {resolved}"
    if diagnostic_column(rows)[1] == "boundary_share":
        measured = validated and any(r.get("validated_bias") is not None for r in rows)
        return note + (" Near boundary: the share of a point's attempts whose outcome the attempt model drew within "
                       "1 cm of its grasp boundary, where it is least accurate (the trust figure; how well it ranks "
                       f"the chain's error: {CHAIN_ERROR_PAGE}). " + replay_sentence(rows[0].get("replay"))
                       + (" The last column is the replay's error that validate measured on this log (replay - "
                          "online, paired by seed)." if measured else ""))
    note += (" Action gap: the mean distance between each cell's own proposals and the logged actions it trains "
             "on (0: its data is what it would have done; large: another policy's data). Compare it between the "
             "cells of one frontier only: in the error map (docs/fidelity.md) it ranked the replay's errors within "
             "a reward but not across rewards, and no value of it marked a cell as within 0.05 of its online runs, "
             "so no cell is exempt from what follows.")
    measured = validated and any(r.get("validated_bias") is not None for r in rows)
    note += (" Success rates are replay estimates of online runs, not online runs"
             + (": the last column is the replay's error that validate measured on this log (replay - online, "
                "paired by seed), where it was measured." if measured else
                "; this log is not validated, and on this task the replay's measured error has been larger than the "
                "differences between policies (docs/fidelity.md): `sparq-replay validate --log <this log>` measures "
                "it against online runs, and `sparq-replay frontier --online` maps the frontier from online runs."))
    return note


