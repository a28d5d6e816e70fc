"""The README's two commands are the ones CI runs."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command_verbatim():
    readme = (ROOT / "README.md").read_text()
    ci_lines = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln and not ln.startswith("#")]
    test_command = ci_lines[-1]
    assert "pytest" in test_command
    assert f"\n{test_command}\n" in readme


def test_readme_main_job_uses_a_shipped_campaign():
    readme = (ROOT / "README.md").read_text()
    assert "collect --config campaigns/quick.toml" in readme
    assert (ROOT / "campaigns" / "quick.toml").exists() and (ROOT / "campaigns" / "paper.toml").exists()
