"""The public surface: what ``sparq_replay/__init__.py`` exports, and a user's own policy written against it alone
(no import from a wing), loaded by ``module:Class``, running in ``collect`` and in a frontier."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import sparq_replay
from sparq_replay.cli import app

from .conftest import TINY_TOML

USER = '''
import sparq_replay as sr

class FirstAttempts:
    """Ask on the first attempt of every episode, while the budget lasts (the gate enforces it)."""

    def __init__(self, config: sr.QueryConfig) -> None:
        self.config = config

    def reset(self, rng) -> None:
        pass

    def decide(self, ctx: sr.StepContext) -> sr.Decision:
        return sr.Decision(ctx.t == 0, "first attempt")
'''


def test_every_public_name_loads_and_is_documented():
    for name in sparq_replay.__all__:
        assert getattr(sparq_replay, name) is not None, name
    assert sparq_replay.__version__ and "open_run" in dir(sparq_replay)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        sparq_replay.nope  # noqa: B018
    doc = sparq_replay.__doc__ or ""
    missing = [n for n in sparq_replay.__all__ if n not in doc and not n.startswith("__")
               and n not in ("ProgressStats", "LearnerDiagnostics", "PolicyLoadError", "RunLog", "LogError", "ConfigError")]
    assert not missing, f"say what these are in the package docstring: {missing}"


def test_importing_the_package_loads_nothing_heavy():
    code = "import sys, sparq_replay; print(any(m in sys.modules for m in ('torch', 'pybullet', 'duckdb')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.fixture()
def user_policy(tmp_path, monkeypatch):
    (tmp_path / "public_user_policy.py").write_text(textwrap.dedent(USER))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "public_user_policy:FirstAttempts"
    sys.modules.pop("public_user_policy", None)


def test_a_user_policy_runs_in_collect_and_in_a_frontier(user_policy, tmp_path, tiny_no_oracle_run):
    runner = CliRunner()
    runs = tmp_path / "runs"
    collected = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--policy", user_policy, "--budget", "10",
                                    "--steps", "120", "--runs", str(runs), "--inline-branch"], env={"COLUMNS": "200"})
    assert collected.exit_code == 0, collected.output
    (run_dir,) = [p for p in runs.iterdir() if p.is_dir()]
    log = sparq_replay.open_run(run_dir, require_complete=True)
    steps = log.read("steps").to_pydict()
    asked = [a for a, q in zip(steps["t"], steps["queried"], strict=True) if q]
    assert asked and set(asked) == {0} and len(asked) <= 12  # first attempts only, within 10 % of 120 steps

    out = tmp_path / "frontier"
    result = runner.invoke(app, ["frontier", "--log", str(tiny_no_oracle_run), "--budgets", "5", "--policy", user_policy,
                                 "--seeds", "1", "--out", str(out), "--jobs", "1", "--curve-points", "1",
                                 "--eval-episodes", "2", "--replay", "logged"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    (row,) = pq.read_table(out / "frontier.parquet").to_pylist()
    assert row["policy"] == user_policy and 0 < row["queries_used"]
