"""The online loop end to end: determinism, a SIGKILL mid-run, --resume to the exact step count."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import duckdb
import pyarrow.compute as pc
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.config import load_campaign
from sparq_replay.log.lock import FolderLockedError
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.online.collect import CollectOptions, collect_run

from .conftest import SHORT_TOML, TINY_TOML, console_script, rows_of, script_env, tiny_config


def _steps_without_wall_time(run_dir: Path):
    table = open_run(run_dir).read("steps")
    return rows_of(table.drop_columns(["wall_time"]).sort_by("step"))


def test_same_seed_gives_the_same_log(tmp_path, tiny_run, monkeypatch):
    """The one determinism test: an independent second run of the fixture's seed, compared value for value.
    It also leaves the system temp folder as it found it (SB3's default logger makes a folder there per run);
    the robot's merged URDF, cached once by content, goes to its own cache folder here."""
    system_tmp = tmp_path / "system-tmp"
    system_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    monkeypatch.setenv("SPARQ_REPLAY_CACHE", str(tmp_path / "assets"))
    manifest = collect_run(tmp_path / "runs", tiny_config(), "random", 0)
    assert list(system_tmp.iterdir()) == []
    tmp_path = tmp_path / "runs"
    again = _steps_without_wall_time(tmp_path / manifest.run_id)
    assert again == _steps_without_wall_time(tiny_run)
    assert rows_of(open_run(tmp_path / manifest.run_id).read("evals")) == rows_of(open_run(tiny_run).read("evals"))


def test_sigkill_leaves_readable_chunks_and_resume_completes_exactly(tmp_path, short_run):
    """The short campaign (80 steps, chunks of 20) killed after its second chunk, resumed by the same command."""
    cmd = [*console_script(), "collect", "--config", str(SHORT_TOML), "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=script_env())
    run_dir = tmp_path / "short-random-s0"
    deadline = time.time() + 120
    while time.time() < deadline:
        chunks = list((run_dir / "steps").glob("chunk-*.parquet")) if run_dir.exists() else []
        if len(chunks) >= 2:
            break
        time.sleep(0.05)
    # One writer per run: while it runs, a second collect of the same run is refused and touches nothing.
    before = sorted(p.name for p in (run_dir / "steps").iterdir())
    with pytest.raises(FolderLockedError, match="another sparq-replay process"):
        collect_run(tmp_path, load_campaign(SHORT_TOML), "random", 0, CollectOptions(resume=True))
    assert set(before) <= {p.name for p in (run_dir / "steps").iterdir()}
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert Manifest.load(run_dir).status == "running"  # killed: never had the chance to say otherwise
    con = duckdb.connect()
    n, distinct, lo = con.execute(
        f"SELECT count(*), count(DISTINCT step), min(step) FROM '{run_dir}/steps/*.parquet'").fetchone()
    assert n >= 40 and n == distinct and lo == 0
    assert n < 80, "the run finished before it could be killed; the test proves nothing"

    # The killed process's lock went with it: the resume (the same command, here in the test's process: a fresh one
    # spends seconds importing torch) is not blocked.
    done = CliRunner().invoke(app, [*cmd[len(console_script()):], "--resume"])
    assert done.exit_code == 0, done.output
    m = Manifest.load(run_dir)
    assert m.status == "complete" and m.steps_done == 80
    steps = open_run(run_dir).read("steps")
    assert sorted(steps.column("step").to_pylist()) == list(range(80))
    # Resumed from a checkpoint, the run is the uninterrupted one: every RNG and the replay buffer came back.
    assert _steps_without_wall_time(run_dir) == _steps_without_wall_time(short_run)
    assert pc.sum(open_run(run_dir).read("episodes").column("length")).as_py() <= 80


@pytest.mark.slow  # about 25 s; the SIGKILL and fault-point tests keep resume in the default suite
def test_ctrl_c_marks_the_run_interrupted_and_resume_finishes(tmp_path):
    cmd = [*console_script(), "collect", "--config", str(TINY_TOML), "--runs", str(tmp_path), "--steps", "200"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=script_env())
    run_dir = tmp_path / "tiny-n200-random-s0"  # --steps names itself in the id
    deadline = time.time() + 120
    while time.time() < deadline and not list((run_dir / "steps").glob("chunk-*.parquet")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert Manifest.load(run_dir).status == "interrupted"
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=script_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(open_run(run_dir).read("steps").column("step").to_pylist()) == list(range(200))


@pytest.mark.slow
def test_always_learns_at_quick_scale(tmp_path):
    """The bar: `always` on the quick campaign reaches >= 95 % held-out success (about 4 minutes)."""
    from sparq_replay.config import load_campaign

    cfg = load_campaign(Path(__file__).resolve().parents[1] / "campaigns" / "quick.toml")
    manifest = collect_run(tmp_path, cfg, "always", 0)
    evals = open_run(tmp_path / manifest.run_id).read("evals").to_pylist()
    assert evals[-1]["success_rate"] >= 0.95


def _small_disk(folder: Path, size: str) -> bool:
    """A tmpfs of ``size`` at ``folder`` (root only); False where it cannot be mounted."""
    import os

    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True).returncode == 0


@pytest.mark.slow  # about 30 s (a tmpfs or RLIMIT_FSIZE run, twice); run with -m slow
def test_a_full_disk_stops_cleanly_and_resume_ends_with_the_uninterrupted_log(tmp_path):
    """Collect onto a disk that fills up (a 400 KiB tmpfs as root, else a 100 KiB file-size limit): one-line error,
    exit 2, the run marked interrupted, everything written before verified sound; with space freed, --resume ends
    with exactly the asked steps and the log of an uninterrupted run."""
    import resource

    from sparq_replay.log.check import check_paths

    toml = tmp_path / "tiny400.toml"  # a small replay buffer: checkpoints of ~150 KiB
    toml.write_text(TINY_TOML.read_text().replace("batch_size = 32", "batch_size = 32\nbuffer_size = 400"))
    reference = collect_run(tmp_path / "ref", load_campaign(toml), "random", 0)
    disk = tmp_path / "disk"
    mounted = _small_disk(disk, "400k")

    def limit() -> None:
        if not mounted:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))

    cmd = [*console_script(), "collect", "--config", str(toml), "--out", str(disk / "runs")]
    try:
        full = subprocess.run(cmd, capture_output=True, text=True, env=script_env(), timeout=300, preexec_fn=limit)
        lines = [line for line in full.stderr.splitlines() if line.startswith("error")]
        assert full.returncode == 2 and len(lines) == 1 and "no space left" in lines[0], full.stderr
        assert "Traceback" not in full.stderr
        run_dir = disk / "runs" / "tiny-random-s0"
        assert Manifest.load(run_dir).status == "interrupted"
        report = check_paths([run_dir])
        assert report.sound and report.files >= 2, report.problems
        if mounted:
            subprocess.run(["mount", "-o", "remount,size=50m", str(disk)], check=True)
        done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=script_env(), timeout=300)
        assert done.returncode == 0, done.stderr
        m = Manifest.load(run_dir)
        assert m.status == "complete" and m.steps_done == 240
        assert _steps_without_wall_time(run_dir) == _steps_without_wall_time(tmp_path / "ref" / reference.run_id)
        assert check_paths([run_dir]).sound
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)], capture_output=True)


def test_a_manifest_without_a_field_added_since_is_thesame_config():
    """A run made before a config field existed resumes under the field's default, and only then."""
    from sparq_replay.config import to_dict
    from sparq_replay.online.collect import same_config

    config = tiny_config()
    recorded = to_dict(config)
    assert same_config(recorded, config)
    older = {**recorded, "env": {k: v for k, v in recorded["env"].items() if k != "shaping_scale"}}
    assert same_config(older, config)  # the field absent, and at its default here
    assert not same_config(older, dataclasses.replace(config, env=dataclasses.replace(config.env, shaping_scale=2.0)))
    assert not same_config({**recorded, "from_the_future": 1}, config)
    assert not same_config({**recorded, "steps": 241}, config)
    assert same_config({**recorded, "policies": ["no_oracle"], "seeds": [7]}, config)  # which runs, not how


def test_a_run_paused_at_a_checkpoint_resumes_to_the_uninterrupted_log(tmp_path, tiny_run):
    """``stop_at`` (tune's rungs): the run stops at its first checkpoint at or past the step, 'paused', with its
    evaluations so far on disk; resumed, it ends with the log of a run that never stopped."""
    config = load_campaign(TINY_TOML)
    paused = collect_run(tmp_path, config, "random", 0, CollectOptions(stop_at=130))
    assert paused.status == "paused" and 130 <= paused.steps_done < 240
    evals = open_run(tmp_path / paused.run_id, require_complete=False).read("evals").column("step").to_pylist()
    assert 120 in evals and max(evals) <= paused.steps_done
    again = collect_run(tmp_path, config, "random", 0, CollectOptions(resume=True, stop_at=10_000))
    assert again.status == "complete" and again.steps_done == 240
    assert _steps_without_wall_time(tmp_path / paused.run_id) == _steps_without_wall_time(tiny_run)
    assert rows_of(open_run(tmp_path / paused.run_id).read("evals")) == rows_of(open_run(tiny_run).read("evals"))


def test_a_checkpoint_written_before_the_modules_moved_still_loads(tmp_path):
    """0.1's flat layout pickled its checkpoint's classes as ``sparq_replay.checkpoint.SessionState`` and the like;
    a run interrupted under it resumes under the wings (``online.checkpoint.MOVED_MODULES``)."""
    import pickle

    from sparq_replay.online.checkpoint import SessionState, load_state
    from sparq_replay.online.step_log import EpisodeAccumulator
    from sparq_replay.sim.oracle import ScriptedOracle

    state = SessionState(steps_done=7, next_episode=2, wall_offset=1.5,
                         extra={"acc": EpisodeAccumulator(), "oracle": ScriptedOracle.__name__}, rng={})
    text = pickle.dumps(state, protocol=0)
    old = text.replace(b"sparq_replay.online.checkpoint", b"sparq_replay.checkpoint").replace(
        b"sparq_replay.online.step_log", b"sparq_replay.step_log")
    assert b"sparq_replay.checkpoint\n" in old and b"sparq_replay.online." not in old
    (tmp_path / "session.pkl").write_bytes(old)
    back = load_state(tmp_path)
    assert isinstance(back, SessionState) and back.steps_done == 7
    assert isinstance(back.extra["acc"], EpisodeAccumulator)


def test_a_complete_run_of_other_settings_is_not_taken_for_the_one_asked(tiny_run):
    """A reused folder's run counts as done only if its manifest holds the asked settings; else collecting it is
    refused by name, never silently read as the asked run."""
    import pytest as _pytest

    from sparq_replay.cluster.pool import LocalPool
    from sparq_replay.online.collect import RunExistsError
    from sparq_replay.online.runs import OnlineRun, finished, run_online

    same = OnlineRun("log", "random", 30.0, 0, tiny_run.parent, load_campaign(TINY_TOML))
    assert same.run_dir == tiny_run and finished(same)
    other = dataclasses.replace(same, config=tiny_config(cube_seed=7))
    assert other.run_dir == tiny_run and not finished(other)
    with _pytest.raises(RunExistsError, match="other settings"):
        run_online([other], LocalPool(1))
