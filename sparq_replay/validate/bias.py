"""A frontier's measured replay bias: the validation of its log, joined onto its summary.

Where ``validate`` has compared a (policy, budget) of the same log and replay mode with online runs on the log's
cubes, the frontier's summary carries the paired difference replay - online of the final outcome, its interval,
the seeds it rests on and the verdict; the table prints it beside each success rate and the chart marks the
bias-corrected point. Cells that were not validated say so (nulls): the bias of one policy says nothing of
another's.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from sparq_replay.errors import SparqError
from sparq_replay.log.integrity import FolderRecords, IntegrityError
from sparq_replay.replay.frontier import RESULTS_ROOT, FrontierStore
from sparq_replay.stats.outcomes import Outcome
from sparq_replay.validate.plan import default_folder

BIAS_COLUMNS = ("validated_bias", "validated_bias_ci_low", "validated_bias_ci_high", "validated_seeds",
                "validated_verdict")


class ValidationReadError(SparqError):
    """A validation folder cannot be read."""


def measured_bias(folder: Path, replay: str) -> dict[tuple[str, float], dict[str, object]]:
    """(policy, budget) -> the validated bias of replay mode ``replay`` on the log's cubes (final outcome)."""
    path = Path(folder) / "summary.parquet"
    if not path.is_file():
        raise ValidationReadError(f"{folder} is not a validation folder (no summary.parquet); run sparq-replay "
                                  "validate first")
    try:
        rows = FolderRecords(Path(folder)).read(path).to_pylist()
    except (IntegrityError, OSError, pa.ArrowInvalid) as err:
        raise ValidationReadError(f"{path}: {err}") from err
    return {(r["policy"], float(r["budget_pct"])): {
        "validated_bias": r["diff"], "validated_bias_ci_low": r["diff_ci_low"],
        "validated_bias_ci_high": r["diff_ci_high"], "validated_seeds": r["paired_seeds"],
        "validated_verdict": r["verdict"]}
        for r in rows if r["replay"] == replay and r["cubes"] == "log" and r["outcome"] == Outcome.FINAL}


def attach_bias(summary: pa.Table, folder: Path, replay: str) -> pa.Table:
    """``summary`` with the :data:`BIAS_COLUMNS` (null where the validation has no such pair)."""
    bias = measured_bias(folder, replay)
    rows = summary.to_pylist()
    for r in rows:
        found = bias.get((r["policy"], float(r["budget_pct"])), {})
        for c in BIAS_COLUMNS:
            r[c] = found.get(c)
    schema = summary.schema
    for c, t in zip(BIAS_COLUMNS, (pa.float64(), pa.float64(), pa.float64(), pa.int64(), pa.string()), strict=True):
        if c not in schema.names:
            schema = schema.append(pa.field(c, t))
    return pa.Table.from_pylist(rows, schema=schema)


def validation_of(run_id: str, given: Path | None = None, results: Path = RESULTS_ROOT) -> Path | None:
    """The validation folder a frontier of run ``run_id`` carries: ``given`` (which must be one), else the default
    folder of that log under ``results`` if it holds a finished validation, else None."""
    if given is None:
        found = default_folder(run_id, results)
        return found if (found / "summary.parquet").is_file() else None
    if not (Path(given) / "summary.parquet").is_file():
        raise ValidationReadError(f"`validation` {given} is not a validation folder (no summary.parquet)")
    return Path(given)


def attach_to_frontier(store: FrontierStore, summary: pa.Table, validation: Path) -> pa.Table:
    """The frontier's summary with the bias that ``validation`` measured for its replay mode, written back."""
    summary = attach_bias(summary, validation, store.plan.replay)
    store.records.write(store.folder / "summary.parquet", summary)
    return summary
