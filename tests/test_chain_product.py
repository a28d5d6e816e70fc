"""The chain as the product (issue 49): the default replay of ``frontier`` and ``validate``, non-causal policies
refused at plan time, a trust figure in every chain cell, one sentence of truth on every replay table, and an
attempt cache trusted as a log is (checksummed, atomic, locked, a corrupt file moved aside and drawn again)."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay.attempts.draws import AttemptCacheWarning, Draws, check_cache, physics_draws, record_path
from sparq_replay.cli import app
from sparq_replay.config import EnvConfig
from tests.conftest import script_env

runner = CliRunner()
DRAWS = 300
"""The chain's attempt model in these tests (tests/test_chain.py's size: a model good enough to walk on)."""


@pytest.fixture
def empty_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache"
    monkeypatch.setenv("SPARQ_CACHE", str(cache))
    return cache


@pytest.fixture(scope="module")
def module_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("chain-product-cache")


def test_help_shows_the_chain_as_the_default_replay():
    frontier = runner.invoke(app, ["frontier", "--help"], env={"COLUMNS": "200"}).output
    validate = runner.invoke(app, ["validate", "--help"], env={"COLUMNS": "200"}).output
    assert "[default: chain]" in frontier
    assert "[default: chain,logged]" in validate


def test_a_non_causal_policy_under_the_chain_is_refused_at_plan_time_on_an_empty_cache(
        tiny_no_oracle_run, tmp_path, empty_cache):
    """Before: the attempt model's physics draws were made (minutes, without a word), then a worker refused."""
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--budgets", "10", "--policy",
                                 "random,hindsight", "--n-seeds", "1", "--out", str(tmp_path / "r")])
    assert result.exit_code == 2, result.output
    assert "cannot replay hindsight" in result.output and "--replay logged" in result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output
    assert not empty_cache.exists() or not list(empty_cache.rglob("*.npz"))  # no draw was made
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(("args", "fragment"), [
    (["--online", "--n-seeds", "1"], "--n-seeds is for a replayed frontier"),
    (["--online", "--replay", "chain"], "--replay is for a replayed frontier"),
    (["--cubes", "log"], "--cubes is for --online only"),
    (["--design", "fixed", "--spending", "pocock"], "--design, --spending are for --online only"),
    (["--replay", "logged", "--attempt-draws", "300"], "attempt-draws"),
])
def test_an_option_without_effect_under_the_others_exits_2_with_the_reason(tiny_no_oracle_run, tmp_path, args,
                                                                           fragment):
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--out", str(tmp_path / "r"), *args])
    assert result.exit_code == 2, result.output
    assert fragment in result.output and len(result.output.strip().splitlines()) == 1
    assert not list((tmp_path / "r").glob("**/*.parquet"))


def test_the_default_frontier_is_the_chain_with_its_trust_figure_and_its_sentence(tiny_no_oracle_run, tmp_path,
                                                                                  monkeypatch, module_cache):
    monkeypatch.setenv("SPARQ_CACHE", str(module_cache))
    out = tmp_path / "results" / "f"
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--budgets", "10", "--policy",
                                 "random,sparq", "--n-seeds", "1", "--curve-points", "1", "--eval-episodes", "2",
                                 "--attempt-draws", str(DRAWS), "--out", str(out), "--jobs", "1"],
                           env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    assert json.loads((out / "frontier.json").read_text())["replay"] == "chain"
    rows = pq.read_table(out / "frontier.parquet").to_pylist()
    steps = rows[0]["steps"]
    for r in rows:  # every step of a chain cell is an attempt on the model
        assert r["model_attempts"] == steps
        assert 0.0 <= r["boundary_share"] <= 1.0 and 0.0 <= r["unsure_share"] <= 1.0
    summary = pq.read_table(out / "summary.parquet").to_pylist()
    assert {s["replay"] for s in summary} == {"chain"}
    assert all(0.0 <= s["boundary_share"] <= 1.0 for s in summary)
    assert "Near boundary" in result.output and "Replay `chain`" in result.output
    assert "docs/results/chain.md" in result.output
    assert "left out" not in result.output  # the policies were asked for: nothing was left out of a default


def test_the_default_policy_list_under_the_chain_is_the_causal_one_and_says_what_it_left_out():
    from sparq_replay.replay.frontier import policies_for
    from sparq_replay.replay.terms import DEFAULT_POLICIES, ReplayMode
    from sparq_replay.report.notes import left_out_note

    kept, left = policies_for(ReplayMode.CHAIN, None)
    assert "hindsight" in left and "hindsight" not in kept and set(kept) | set(left) == set(DEFAULT_POLICIES)
    assert policies_for(ReplayMode.LOGGED, None) == (DEFAULT_POLICIES, ())
    note = left_out_note(ReplayMode.CHAIN)
    assert note is not None and "hindsight" in note and "--replay logged" in note
    assert left_out_note(ReplayMode.LOGGED) is None


def test_a_relabelled_logs_label_sources_survive_the_store(tiny_no_oracle_run, tmp_path):
    """The bug of issue 50: the frontier schema dropped ``labels_from_*``, so ``labels_note`` was always None for a
    relabelled log's front. Through the store (written, read back, assembled) the counts now arrive."""
    from sparq_replay.replay.cell import CellResult
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore
    from sparq_replay.replay.stream import load_replay_log
    from sparq_replay.replay.terms import ReplayMode
    from sparq_replay.report.notes import labels_note

    log = load_replay_log(tiny_no_oracle_run)
    plan = FrontierPlan(str(tiny_no_oracle_run), (10.0,), ("random",), (1,), 1, 2, replay=ReplayMode.CHAIN)
    store = FrontierStore(tmp_path / "f", plan, log)
    (spec,) = plan.cells()
    from sparq_replay.replay.schema import FRONTIER

    zero = {pa.types.is_floating: 0.0, pa.types.is_integer: 0, pa.types.is_boolean: True, pa.types.is_string: "x"}
    row = {f.name: next(v for test, v in zero.items() if test(f.type)) for f in FRONTIER}
    row.update({"policy": "random", "budget_pct": 10.0, "seed": 1, "success_rate": 0.5, "labels_from_person": 7,
                "labels_from_teacher_model": 5})
    store.save_cell(spec, CellResult(row, [3], []))
    frontier, _ = store.assemble()
    said = labels_note(frontier)
    assert said is not None and "7 the person's" in said and "5 the teacher model's" in said
    del row["labels_from_person"], row["labels_from_teacher_model"]
    other = FrontierStore(tmp_path / "g", plan, log)
    other.save_cell(spec, CellResult(row, [3], []))
    assert labels_note(other.assemble()[0]) is None  # a scripted teacher's log says nothing


def _tiny_physics() -> EnvConfig:
    return EnvConfig(phase_steps=15)


def test_a_flipped_byte_in_a_cached_draws_file_is_moved_aside_and_drawn_again(tmp_path):
    env = _tiny_physics()
    first = physics_draws(env, 40, seed=7, folder=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    assert json.loads(record_path(path).read_text())["draws"] == 40
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    report = check_cache(tmp_path)
    assert report.files == 1 and len(report.problems) == 1 and "do not match" in report.problems[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = physics_draws(env, 40, seed=7, folder=tmp_path)
    said = [w for w in caught if issubclass(w.category, AttemptCacheWarning)]
    assert len(said) == 1 and "moved aside" in str(said[0].message) and "\n" not in str(said[0].message)
    assert list(tmp_path.glob("*.npz.corrupt-*"))
    assert again.to_bytes() == first.to_bytes()  # the same draws, drawn again
    assert check_cache(tmp_path).problems == []


def test_a_cached_file_without_its_record_is_unverified_not_read(tmp_path):
    env = _tiny_physics()
    physics_draws(env, 30, seed=8, folder=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    record_path(path).unlink()
    report = check_cache(tmp_path)
    assert report.problems == [] and len(report.unrecorded) == 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        physics_draws(env, 30, seed=8, folder=tmp_path)
    assert any("no checksum record" in str(w.message) for w in caught)


DRAW_ONCE = """
import hashlib, sys
from pathlib import Path
from sparq_replay.attempts.draws import physics_draws
from sparq_replay.config import EnvConfig
d = physics_draws(EnvConfig(phase_steps=15), 60, seed=9, folder=Path(sys.argv[1]))
print(hashlib.blake2b(d.to_bytes()).hexdigest())
"""


def test_two_processes_drawing_at_once_on_an_empty_cache_both_succeed_with_equal_draws(tmp_path):
    folder = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, "-c", DRAW_ONCE, str(folder)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=script_env()) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-2000:] for _, e in outs]
    digests = {o.strip() for o, _ in outs}
    assert len(digests) == 1
    (path,) = folder.glob("*.npz")
    assert digests == {__import__("hashlib").blake2b(Draws.load(path).to_bytes()).hexdigest()}
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_check_finds_a_corrupt_cache_file(tiny_no_oracle_run, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("SPARQ_CACHE", str(cache))
    physics_draws(_tiny_physics(), 30, seed=10)
    (path,) = (cache / "attempts").glob("*.npz")
    ok = runner.invoke(app, ["check", str(tiny_no_oracle_run)])
    assert ok.exit_code == 0 and "attempt cache" in ok.output and "0 corrupt" in ok.output, ok.output
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF
    path.write_bytes(bytes(data))
    bad = runner.invoke(app, ["check", str(tiny_no_oracle_run)])
    assert bad.exit_code == 2 and f"problem: {path}" in bad.output


def test_a_cells_trust_fields_are_in_the_frontier_schema():
    from sparq_replay.replay.schema import FRONTIER

    for name in ("model_attempts", "boundary_share", "unsure_share", "labels_from_person",
                 "labels_from_teacher_model"):
        assert name in FRONTIER.names
    table = pa.Table.from_pylist([{"policy": "random"}], schema=FRONTIER)
    assert table.column("boundary_share").null_count == 1
