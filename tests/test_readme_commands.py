"""The runnable commands of the README and of the docs pages that show commands, run as shown (with tiny
settings where they would be long).

Every fenced block marked ``<!-- runnable (...) -->`` in :data:`PAGES` is run: the README's first (the main job) in
a fresh folder with the shipped campaigns made tiny, every later one in a fresh copy of the folder the main job
left, as a user on a fresh clone would. The getting-started page opens with the same main job (checked). The
rewriting only shrinks sizes (steps, seeds, held-out cubes); the commands, their options and the paths they read
are the pages'.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app

from .conftest import TINY_TOML, console_script, script_env

ROOT = Path(__file__).resolve().parents[1]
MARK = "<!-- runnable (tests/test_readme_commands.py) -->"
SLOW_MARK = "<!-- runnable, slow (tests/test_readme_commands.py) -->"
"""A block that takes a minute even at tiny sizes (several collects, a frontier): run under ``-m slow``."""


NOT_RUN = re.compile(r"<!-- not run \(tests/test_readme_commands\.py\): (?P<why>\S.*\S) -->")
"""A block a test cannot type as shown (an installation step, a person's answers, a cluster of machines): the mark
names why, and where the same path is tested instead."""
COMMAND = re.compile(r"^\s*(sparq-replay|\.venv/bin/|python3? |pip |ray |source )")
"""A line a user would type at a shell prompt."""


def _pages() -> tuple[str, ...]:
    """The README, getting-started (it opens with the README's main job), then every other page in name order."""
    rest = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").rglob("*.md"))
    return ("README.md", "docs/getting-started.md", *[p for p in rest if p != "docs/getting-started.md"])


PAGES = _pages()


def _joined(lines: list[str]) -> list[str]:
    """Shell lines with their backslash continuations joined, as the shell reads them."""
    out: list[str] = []
    for line in lines:
        if out and out[-1].endswith("\\"):
            out[-1] = out[-1][:-1].rstrip() + " " + line.strip()
        else:
            out.append(line)
    return out


def fenced_blocks(page: str) -> list[tuple[str, str, list[str]]]:
    """(the line above, language, lines) of every fenced block of one page, in its order."""
    lines = (ROOT / page).read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        if lines[i].startswith("```"):
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            blocks.append((lines[i - 1].strip() if i else "", lines[i].strip().removeprefix("```"), lines[i + 1:end]))
            i = end
        i += 1
    return blocks


def page_blocks(page: str) -> list[tuple[str, list[str], bool]]:
    """(language, lines, slow) of every marked fenced block of one page, in its order."""
    return [(lang, _joined(lines) if lang == "bash" else lines, above == SLOW_MARK)
            for above, lang, lines in fenced_blocks(page) if above in (MARK, SLOW_MARK)]


def runnable_blocks() -> list[tuple[str, list[str], bool]]:
    """Every page's blocks, the README's first; the getting-started page's main job (its first) is the README's
    and is not run twice."""
    readme = page_blocks("README.md")
    guide = page_blocks("docs/getting-started.md")
    assert guide and guide[0][1] == readme[0][1], "docs/getting-started.md opens with the README's main job"
    return readme + guide[1:] + [b for page in PAGES[2:] for b in page_blocks(page)]


SMALL = [  # (pattern, replacement): sizes only
    (r"--steps \d+", "--steps 60"),
    (r"--n-seeds \d+", "--n-seeds 1"),
    (r"--max-seeds \d+", "--max-seeds 3"),
    (r"sparq-replay model(?=\s|$)", "sparq-replay model --draws 300 --held-out 100"),
]
FRONTIER_SMALL = (("--n-seeds", 1), ("--curve-points", 1), ("--eval-episodes", 2))
CHAIN_SMALL = (("--attempt-draws", 300),)
"""A chain frontier's attempt model on 300 physics draws instead of 20,000 (a size: tests/test_chain.py's)."""


def _frontier_small(command: str) -> tuple[tuple[str, int], ...]:
    """The sizes a frontier command is shrunk by: a chain's (the default replay) its attempt model's too."""
    chain = "--replay" not in command or re.search(r"--replay chain(\s|$)", command) is not None
    return FRONTIER_SMALL + (CHAIN_SMALL if chain else ())


def _validates_chain(command: str) -> bool:
    """Whether a validate command's replays include the chain (its default ``chain,logged`` does)."""
    asked = re.search(r"--replay (\S+)", command)
    return asked is None or "chain" in asked.group(1).split(",")


def shell_command(line: str) -> str:
    """One README line as this test runs it: the installed console script and interpreter, tiny sizes."""
    cmd = line.split(" # ")[0].strip()
    install = re.match(r"python3 -m venv \.venv && \.venv/bin/pip install (--no-compile )?-e \.( && |$)", cmd)
    if install:  # installed already
        cmd = cmd[install.end():]
        if not cmd:
            return "true"
    script = console_script()[0]
    cmd = re.sub(r"(\.venv/bin/)?sparq-replay ", f"{script} ", cmd)
    cmd = re.sub(r"^python ", f"{sys.executable} ", cmd)
    for pattern, repl in SMALL:
        cmd = re.sub(pattern, repl, cmd)
    parts = cmd.split(" && ")
    parts = [p + "".join(f" {flag} {value}" for flag, value in _frontier_small(p) if flag not in p)
             if f"{script} frontier" in p and "--online" not in p else p for p in parts]
    parts = [p + " --attempt-draws 300" if f"{script} validate" in p and _validates_chain(p) else p for p in parts]
    return " && ".join(parts)


def tiny_campaigns(folder: Path) -> None:
    """The shipped campaigns, each with the tiny test campaign's sizes under its own name and policies."""
    shutil.copytree(ROOT / "campaigns", folder / "campaigns")
    shutil.copytree(ROOT / "examples", folder / "examples")  # the tutorial's policy, as a fresh clone has it
    tiny = TINY_TOML.read_text()
    for name, policies in (("quick", '["no_oracle"]'), ("paper", '["no_oracle", "random", "always", "sparq"]')):
        text = tiny.replace('name = "tiny"', f'name = "{name}"').replace('policies = ["random"]', f"policies = {policies}")
        text = text.replace("steps = 240", "steps = 110").replace("episodes = 4", "episodes = 2")
        (folder / "campaigns" / f"{name}.toml").write_text(text)


@pytest.fixture(scope="module")
def after_main_job(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("readme") / "clone"
    folder.mkdir()
    tiny_campaigns(folder)
    lang, lines, _ = runnable_blocks()[0]
    assert lang == "bash" and any("frontier" in line for line in lines), "the first runnable block is the main job"
    for line in lines:
        _run(line, folder)
    return folder


SHELL = re.compile(r"&&|\||;|>|<|\$|`|^\w+=")
"""What makes a line the shell's to run rather than one command's."""


def _run(line: str, cwd: Path, in_process: bool = False) -> None:
    """One line run as the page shows it. With ``in_process``, a line that is one ``sparq-replay`` command and no
    more is given to the same command-line app in this process (the same parsing, code and files; it saves the
    3-4 s a fresh process spends importing torch, about a minute of the suite); anything else, and the main job
    itself, through the shell with the installed console script."""
    command = shell_command(line)
    script = console_script()[0]
    if in_process and command.startswith(f"{script} ") and not SHELL.search(command):
        with pytest.MonkeyPatch.context() as mp:
            mp.chdir(cwd)
            result = CliRunner().invoke(app, shlex.split(command)[1:], env={"COLUMNS": "200"})
        assert result.exit_code == 0, f"README command failed: {line}\n{result.output[-2000:]}\n{result.exception!r}"
        return
    done = subprocess.run(command, shell=True, cwd=cwd, capture_output=True, text=True,
                          env={**script_env(), "COLUMNS": "200"}, timeout=600)
    assert done.returncode == 0, f"README command failed: {line}\n{done.stderr[-2000:]}"


def test_there_are_runnable_blocks():
    assert len(runnable_blocks()) >= 4


def unmarked_command_blocks(pages: tuple[str, ...] = PAGES) -> list[str]:
    """Every shell block of the pages that shows a command and is marked neither runnable nor not run (with a
    reason): ``page: first line``."""
    found = []
    for page in pages:
        for above, lang, lines in fenced_blocks(page):
            shown = lang in ("bash", "sh", "shell", "console") and any(COMMAND.match(line) for line in lines)
            if shown and above not in (MARK, SLOW_MARK) and not NOT_RUN.fullmatch(above):
                found.append(f"{page}: {lines[0]}")
    return found


def test_every_command_a_page_shows_is_run_by_this_test_or_says_why_not():
    assert unmarked_command_blocks() == []


def test_the_mark_check_finds_a_planted_unmarked_block(tmp_path, monkeypatch):
    page = tmp_path / "docs" / "planted.md"
    page.parent.mkdir()
    page.write_text("text\n\n```bash\nsparq-replay frontier --budgets 5\n```\n\n"
                    "<!-- not run (tests/test_readme_commands.py):  -->\n```bash\nsparq-replay check runs\n```\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert unmarked_command_blocks(("docs/planted.md",)) == ["docs/planted.md: sparq-replay frontier --budgets 5",
                                                             "docs/planted.md: sparq-replay check runs"]


def test_the_main_job_benchmark_times_the_readmes_commands():
    """benchmarks/bench_main_job.py reads the main job from the README itself: the same commands this test runs."""
    spec = importlib.util.spec_from_file_location("bench_main_job", ROOT / "benchmarks" / "bench_main_job.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main_job(ROOT / "README.md") == page_blocks("README.md")[0][1]
    assert len(bench.main_job(ROOT / "README.md")) == 3


@pytest.mark.parametrize("index", [pytest.param(i, marks=[pytest.mark.slow] if block[2] else [])
                                   for i, block in enumerate(runnable_blocks()) if i > 0])
def test_a_readme_block_runs_after_the_main_job(index, after_main_job, tmp_path):
    lang, lines, _ = runnable_blocks()[index]
    folder = tmp_path / "clone"
    shutil.copytree(after_main_job, folder)
    if lang == "sql":
        con = duckdb.connect()
        with pytest.MonkeyPatch.context() as mp:
            mp.chdir(folder)
            assert con.execute("\n".join(lines)).fetchall(), "the README's SQL returned no rows"
        return
    assert lang == "bash"
    for line in lines:
        if line.strip() and not line.startswith("#"):
            _run(line, folder, in_process=True)
