"""Checksums and `sparq-replay check`: every fault the issue names is found, named in one line, and exits 2."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from sparq_replay.log.check import check_paths
from sparq_replay.log.manifest import Manifest
from sparq_replay.replay.stream import load_replay_log

from .conftest import console_script, script_env


def _copy(src, tmp_path, name="run"):
    dst = tmp_path / name
    shutil.copytree(src, dst)
    return dst


def _flip(path, at):
    data = bytearray(path.read_bytes())
    data[int(len(data) * at)] ^= 0xFF
    path.write_bytes(bytes(data))


def test_a_sound_run_and_results_folder_check_clean(tiny_no_oracle_run, tiny_frontier):
    results, _ = tiny_frontier
    report = check_paths([tiny_no_oracle_run, results])
    assert report.sound, report.problems
    assert report.runs == 1 and report.results == 1 and report.files > 10 and not report.unverified
    assert Manifest.load(tiny_no_oracle_run).files["steps/part-0000.parquet"]["rows"] == 240


@pytest.mark.parametrize("at", [0.3, 0.5, 0.7])
def test_a_flipped_byte_is_found_by_check_and_refused_by_the_replay(tiny_no_oracle_run, tmp_path, at):
    run = _copy(tiny_no_oracle_run, tmp_path)
    _flip(run / "steps" / "part-0000.parquet", at)
    report = check_paths([run])
    assert len(report.problems) == 1 and "checksum mismatch" in report.problems[0]
    with pytest.raises(ValueError, match="checksum mismatch"):
        load_replay_log(run)


def test_every_named_fault_is_one_problem_line(tiny_no_oracle_run, tmp_path):
    truncated = _copy(tiny_no_oracle_run, tmp_path, "truncated")
    f = truncated / "episodes" / "part-0000.parquet"
    f.write_bytes(f.read_bytes()[:-100])
    missing = _copy(tiny_no_oracle_run, tmp_path, "missing")
    (missing / "evals" / "part-0000.parquet").unlink()
    junk = _copy(tiny_no_oracle_run, tmp_path, "junk")
    (junk / "steps" / "chunk-000000000999.parquet").write_text("not parquet")
    lying = _copy(tiny_no_oracle_run, tmp_path, "lying")
    m = json.loads((lying / "manifest.json").read_text())
    m["rows"]["steps"] = 999
    (lying / "manifest.json").write_text(json.dumps(m))
    expect = {"truncated": "bytes, recorded", "missing": "recorded in the manifest but missing",
              "junk": "not in the manifest", "lying": "the manifest says 999"}
    for name, fragment in expect.items():
        report = check_paths([tmp_path / name])
        assert len(report.problems) == 1 and fragment in report.problems[0], (name, report.problems)
    proc = subprocess.run([*console_script(), "check", str(tmp_path)], capture_output=True, text=True,
                          env={**script_env(), "SPARQ_CACHE": str(tmp_path / "cache")}, timeout=120)
    lines = proc.stdout.strip().splitlines()
    # (an empty attempt cache: no line of its own)
    assert proc.returncode == 2 and len(lines) == 5 and lines[-1].startswith("checked 4 run(s)") and "4 problem" in lines[-1]
    assert all(line.startswith("problem: ") for line in lines[:-1])


def test_a_corrupt_results_cell_is_found_and_refused(tiny_frontier, tiny_no_oracle_run, tmp_path):
    from sparq_replay.replay.frontier import FrontierError, FrontierStore

    results, store = tiny_frontier
    folder = _copy(results / "frontier-tiny", tmp_path, "f")
    cell = sorted((folder / "cells").glob("*.curves.parquet"))[0]
    _flip(cell, 0.5)
    report = check_paths([folder])
    assert len(report.problems) == 1 and "checksum mismatch" in report.problems[0] and cell.name in report.problems[0]
    copy = FrontierStore(folder, store.plan, load_replay_log(tiny_no_oracle_run))
    with pytest.raises(FrontierError, match="checksum mismatch"):
        copy.load("curves")
