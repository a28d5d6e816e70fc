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


def test_the_tutorials_policy_is_the_example_file_and_runs_on_its_own():
    """The tutorial shows examples/first_attempts.py from its imports on (so the two cannot drift), and the block
    runs as a user would paste it: its imports are in it."""
    import re

    page = (ROOT / "docs" / "tutorial.md").read_text()
    (block,) = re.findall(r"```python\n(from typing import ClassVar.*?)```", page, flags=re.S)
    example = (ROOT / "examples" / "first_attempts.py").read_text()
    assert example.rstrip().endswith(block.rstrip()) and block.strip() in example
    scope: dict = {}
    exec(compile(block, "tutorial.md", "exec"), scope)  # the page's own code, as a user runs it
    policy = scope["FirstAttempts"](scope["QueryConfig"](cooldown=2))
    assert policy.cooldown == 2 and not policy.reads_progress
