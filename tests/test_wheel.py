"""A user's install: the wheel, built from this tree, installed into a fresh venv, run from a folder that is not
the repository: ``--version``, ``campaigns`` and the main job with ``--config quick`` at a tiny size.

The fresh venv gets the wheel alone (``--no-deps``); its dependencies come from this test environment's
site-packages on ``PYTHONPATH`` (the multi-GB torch and the rest are not installed again), and the test checks
that ``sparq_replay`` itself is imported from the wheel, not from the source tree."""

from __future__ import annotations

import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # about a minute: an isolated wheel build, a venv, a tiny collect and frontier (run with -m slow)
def test_the_wheel_works_outside_the_repository(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
                   check=True, capture_output=True, timeout=600)
    (wheel,) = wheels.glob("sparq_replay-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--no-deps", str(wheel)], check=True,
                   capture_output=True, timeout=600)
    elsewhere = tmp_path / "user"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(site.getsitepackages()), "COLUMNS": "200"}
    env.pop("SPARQ_RUNS", None)
    env.pop("SPARQ_RESULTS", None)

    def run(*args: str) -> str:
        done = subprocess.run([str(venv / "bin" / "sparq-replay"), *args], cwd=elsewhere, env=env,
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"{args}: {done.stderr[-2000:]}"
        return done.stdout

    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import sparq_replay; print(sparq_replay.__file__)"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, check=True).stdout
    assert str(venv) in where and str(ROOT) not in where
    assert run("--version").startswith("sparq-replay ")
    assert "quick" in run("campaigns")
    run("collect", "--config", "quick", "--steps", "60", "--resume")
    run("frontier", "--budgets", "10", "--policy", "random", "--n-seeds", "1", "--curve-points", "1",
        "--eval-episodes", "2", "--attempt-draws", "300")
    assert (elsewhere / "runs" / "quick-n60-no_oracle-s0" / "manifest.json").exists()
    assert (elsewhere / "results" / "frontier-quick-n60-no_oracle-s0" / "frontier.parquet").exists()
    assert run("sql", "SELECT count(*) AS n FROM steps").strip()
