"""Fault injection: collect and frontier killed (SIGKILL) at the moments hardest to survive, then resumed; the
result must be exactly the uninterrupted one. ``benchmarks/fault_injection.py`` adds kills at random moments."""

from __future__ import annotations

import subprocess

import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.faults import ENV
from sparq_replay.log.check import check_paths
from sparq_replay.log.manifest import Manifest

from .conftest import SHORT_TOML, console_script, script_env, tables_without_wall_time

#: In the default suite: a kill between a compaction's two renames (it found a run doubled on resume). The others,
#: the middle of a checkpoint swap among them, run with ``-m slow`` (about 20 s each).
FAST = ["compact-mid-swap:2"]
SLOW = ["checkpoint-mid-swap:2", "manifest:3", "compact-before-swap:1", "after-compact"]
POINTS = [*FAST, *(pytest.param(p, marks=pytest.mark.slow) for p in SLOW)]


@pytest.mark.parametrize("point", POINTS)
def test_collect_killed_at_a_fail_point_resumes_to_the_uninterrupted_log(point, tmp_path, short_run):
    """The short campaign (80 steps: four chunks, two evaluations, the final compaction) killed at the point."""
    cmd = [*console_script(), "collect", "--config", str(SHORT_TOML), "--out", str(tmp_path)]
    killed = subprocess.run(cmd, capture_output=True, text=True, env={**script_env(), ENV: point}, timeout=300)
    assert killed.returncode == -9, f"the fail point {point} was never reached: {killed.stderr[-300:]}"
    done = CliRunner().invoke(app, [*cmd[len(console_script()):], "--resume"])  # in this process: no fresh imports
    assert done.exit_code == 0, done.output
    run_dir = tmp_path / "short-random-s0"
    assert Manifest.load(run_dir).status == "complete" and check_paths([run_dir]).sound
    assert tables_without_wall_time(run_dir) == tables_without_wall_time(short_run)
