"""Tune's replay cells are kept as a frontier's are: written through the study folder's checksummed records, verified
when read, and covered by ``sparq-replay check``."""

from __future__ import annotations

import json

import pytest

from sparq_replay.log.check import check_paths
from sparq_replay.replay.cell import CellResult, CellSpec
from sparq_replay.replay.cell_store import CellStoreError
from sparq_replay.tune.plan import RECORD, TuneError
from sparq_replay.tune.screen import cell_store


def _flip(path, at: int = -20) -> None:
    data = bytearray(path.read_bytes())
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))


def test_a_flipped_byte_in_a_tune_cell_is_named_by_the_study_and_by_check(tmp_path):
    study = tmp_path / "tune-study"
    cache = cell_store(study)
    (study / RECORD).write_text(json.dumps({"log_run_id": "x"}))
    spec = CellSpec("random", 10.0, 3, str(tmp_path / "log"))
    # A result as a walk returns it (the row's values are arbitrary: the store keeps what it is given).
    cache.save(spec, CellResult({"policy": "random", "budget_pct": 10.0, "seed": 3, "success_rate": 0.7}, [], []))
    assert cache.finished(spec) and cache.row(spec)["success_rate"] == 0.7
    assert check_paths([study]).problems == []

    cell = cache.path(spec, "frontier")
    _flip(cell)
    with pytest.raises(CellStoreError, match="delete"):
        cache.row(spec)
    problems = check_paths([study]).problems
    assert len(problems) == 1 and cell.name in problems[0]


def test_a_study_of_the_old_layout_is_refused_not_screened_again(tmp_path):
    study = tmp_path / "old-study"
    (study / "replay").mkdir(parents=True)
    (study / "replay" / "random-b10-s3-e50x1.parquet").write_bytes(b"a cell of 0.5")
    with pytest.raises(TuneError, match=r"0\.5 or earlier"):
        cell_store(study)
