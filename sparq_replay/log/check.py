"""``sparq-replay check``: every run and results folder under the given paths verified against its records.

A run: its manifest, every file's checksum, size and row count, no file the manifest does not know, the rows
per table against the manifest, the steps 0..n-1 without gaps, the schema version. A results folder (frontier,
validation): every recorded file's checksum, no unrecorded Parquet, every finished cell whole. One line per
problem; a run or folder written before checksums existed is read unverified and counted as such. A run or
frontier made with other numerics than this machine's (``numerics``: another MKL code path, other versions, or
none recorded) is sound but not what this machine makes: one note each, not a problem.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from sparq_replay import numerics
from sparq_replay.log.integrity import CHECKSUMS, check_file
from sparq_replay.log.manifest import MANIFEST, Manifest, ManifestError
from sparq_replay.log.schema import TABLES, version_1

RESULT_RECORDS = ("frontier.json", "validation.json", "tune.json")
HUMAN, ANSWERS = "human", "answers"
"""A run's person-given answers (``label/answers.py``): ``<run>/human/answers/*.parquet``, recorded in
``<run>/human/checksums.json``."""
MAX_DEPTH = 5


@dataclass
class CheckReport:
    """What ``check`` found."""

    problems: list[str] = field(default_factory=list)
    runs: int = 0
    results: int = 0
    files: int = 0
    unverified: list[str] = field(default_factory=list)
    """Runs or folders without checksum records (written before they existed)."""
    other_numerics: list[str] = field(default_factory=list)
    """'<folder>: <what differs>' for each run or frontier whose numerics are not this machine's."""

    @property
    def sound(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        base = (f"checked {self.runs} run(s), {self.results} results folder(s), {self.files} file(s): "
                f"{len(self.problems)} problem(s)")
        if self.unverified:
            base += f"; {len(self.unverified)} without checksums (written before they were recorded), read unverified"
        if self.other_numerics:
            base += (f"; {len(self.other_numerics)} made with other numerics than this machine's "
                     f"({numerics.numerics_label(numerics.here())}): sound, but not what the same command makes here")
        return base


def check_paths(paths: list[Path]) -> CheckReport:
    report = CheckReport()
    for p in paths:
        if not Path(p).exists():
            report.problems.append(f"{p}: does not exist")
            continue
        _walk(Path(p), report, 0)
    return report


def _walk(path: Path, report: CheckReport, depth: int) -> None:
    if (path / MANIFEST).exists():
        check_run(path, report)
    elif any((path / name).exists() for name in RESULT_RECORDS):
        check_results(path, report)
        for child in sorted(path.iterdir()):  # a validation folder holds runs and frontier folders
            if child.is_dir() and depth < MAX_DEPTH:
                _walk(child, report, depth + 1)
    elif path.is_dir() and depth < MAX_DEPTH:
        for child in sorted(path.iterdir()):
            if child.is_dir() and not child.name.startswith("."):
                _walk(child, report, depth + 1)


def check_run(run_dir: Path, report: CheckReport) -> None:
    report.runs += 1
    try:
        m = Manifest.load(run_dir)
    except ManifestError as err:
        report.problems.append(str(err))
        return
    if not m.files:
        report.unverified.append(str(run_dir))
    differ = numerics.numerics_differences(m.platform, numerics.here())
    if differ:
        report.other_numerics.append(f"{run_dir}: {'; '.join(differ)}")
    start = len(report.problems)
    for table, schema in TABLES.items():
        rows = 0
        for f in sorted((run_dir / table).glob("*.parquet")):
            meta = _check_file(f, m.files, f"{table}/{f.name}", "the manifest", report)
            if meta is None:
                continue
            n = meta.metadata.num_rows
            got = meta.schema_arrow
            if not (got.equals(schema, check_metadata=False) or got.equals(version_1(table), check_metadata=False)):
                report.problems.append(f"{f}: does not match the {table} schema (version {m.schema_version})")
            rows += n
        for rel in m.files:
            if rel.startswith(f"{table}/") and not (run_dir / rel).exists():
                report.problems.append(f"{run_dir / rel}: recorded in the manifest but missing")
        if table in m.rows and rows != m.rows[table] and len(report.problems) == start:
            report.problems.append(f"{run_dir}: {rows} {table} rows, the manifest says {m.rows[table]}")
    if len(report.problems) == start:  # sound files: their steps must be whole too
        _check_steps(run_dir, m, report)
    _check_human(run_dir / HUMAN, report)


def _check_human(folder: Path, report: CheckReport) -> None:
    """The answer table's chunks against their records, if the run has one."""
    if not folder.exists():
        return
    records: dict[str, dict] = {}
    try:
        records = json.loads((folder / CHECKSUMS).read_text())
    except FileNotFoundError:
        pass
    except (OSError, json.JSONDecodeError) as err:
        report.problems.append(f"{folder / CHECKSUMS}: unreadable ({err})")
        return
    for f in sorted((folder / ANSWERS).glob("*.parquet")):
        _check_file(f, records, f"{ANSWERS}/{f.name}", str(folder / CHECKSUMS), report)
    for rel in records:
        if not (folder / rel).exists():
            report.problems.append(f"{folder / rel}: recorded but missing (an answer never acknowledged, if the "
                                   "label server was killed: reopening the session drops its record)")


def _check_steps(run_dir: Path, m: Manifest, report: CheckReport) -> None:
    files = sorted((run_dir / "steps").glob("*.parquet"))
    if not files:
        return
    steps = sorted(v for f in files for v in pq.read_table(f, columns=["step"]).column("step").to_pylist())
    if steps != list(range(len(steps))):
        report.problems.append(f"{run_dir}: steps are not 0..{len(steps) - 1} without gaps or repeats")
    elif m.status == "complete" and len(steps) != m.steps_done:
        report.problems.append(f"{run_dir}: {len(steps)} steps, the manifest says {m.steps_done}")


def _check_file(f: Path, records: dict[str, dict], key: str, where: str, report: CheckReport) -> pq.ParquetFile | None:
    """One file against its record (if the folder keeps records): known, same bytes, Parquet, same rows; the
    opened file, or None after reporting what is wrong."""
    report.files += 1
    record = records.get(key)
    if records and record is None:
        report.problems.append(f"{f}: not in {where} (no writer committed it)")
        return None
    problem = check_file(f, record)
    if problem:
        report.problems.append(problem)
        return None
    try:
        meta = pq.ParquetFile(f)
    except (OSError, pa.ArrowInvalid) as err:
        report.problems.append(f"{f}: not a readable Parquet file ({' '.join(str(err).split())})")
        return None
    if record is not None and meta.metadata.num_rows != record["rows"]:
        report.problems.append(f"{f}: {meta.metadata.num_rows} rows, recorded {record['rows']}")
    return meta


def check_results(folder: Path, report: CheckReport) -> None:
    report.results += 1
    for name in RESULT_RECORDS:
        meta = folder / name
        if meta.exists():
            try:
                record = json.loads(meta.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
                report.problems.append(f"{meta}: unreadable ({err})")
                continue
            made = record.get("numerics", numerics.UNRECORDED) if isinstance(record, dict) else numerics.UNRECORDED
            if name == "frontier.json" and made != numerics.numerics_label(numerics.here()):
                report.other_numerics.append(f"{folder}: cells made with numerics {made}")
    records: dict[str, dict] = {}
    if (folder / CHECKSUMS).exists():
        try:
            records = json.loads((folder / CHECKSUMS).read_text())
        except (OSError, json.JSONDecodeError) as err:
            report.problems.append(f"{folder / CHECKSUMS}: unreadable ({err})")
    if not records:
        report.unverified.append(str(folder))
    own = [*sorted(folder.glob("*.parquet")), *sorted((folder / "cells").glob("*.parquet")),
           *sorted((folder / "replay").glob("*.parquet"))]  # the cell store; a tuning study of 0.5 or earlier
    for f in own:
        _check_file(f, records, str(f.relative_to(folder)), CHECKSUMS, report)
    for rel in records:
        if not (folder / rel).exists():
            report.problems.append(f"{folder / rel}: recorded in {CHECKSUMS} but missing")
    for marker in sorted((folder / "cells").glob("*.frontier.parquet")):
        cell = marker.name[: -len(".frontier.parquet")]
        for part in ("queries", "curves"):
            if not (folder / "cells" / f"{cell}.{part}.parquet").exists():
                report.problems.append(f"{folder / 'cells' / cell}: finished, but its {part} file is missing")
