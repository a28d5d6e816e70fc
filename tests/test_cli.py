"""The CLI: help for every command, every bad input as a one-line error with exit 2, nothing overwritten."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app

from .conftest import TINY_TOML, console_script, script_env

runner = CliRunner()


def command_names() -> list[str]:
    import typer.main

    group = typer.main.get_command(app)
    return list(group.commands)  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", command_names())
def test_every_command_has_help(name):
    result = runner.invoke(app, [name, "--help"])
    assert result.exit_code == 0
    group = __import__("typer").main.get_command(app)
    assert group.commands[name].help, f"{name} has no help text"  # type: ignore[attr-defined]


def _one_line_error(result, fragment: str) -> None:
    assert result.exit_code == 2, result.output
    text = result.output.strip()
    assert "Traceback" not in text
    assert fragment in text, text


@pytest.mark.parametrize(("args", "fragment"), [
    (["--policy", "nope"], "unknown query policy"),
    (["--policy", "random,random"], "duplicate"),
    (["--budget", "150"], "outside [0, 100]"),
    (["--budget", "-1"], "outside [0, 100]"),
    (["--steps", "0"], "steps must be > 0"),
    (["--steps", "-5"], "steps must be > 0"),
    (["--seeds", "1,x"], "--seeds"),
    (["--policy", "no_such_mod:Cls"], "cannot import"),
    (["--seed", "1", "--seeds", "1,2"], "not both"),
])
def test_bad_collect_options(tmp_path, args, fragment):
    result = runner.invoke(app, ["collect", "--out", str(tmp_path), *args])
    _one_line_error(result, fragment)
    assert not any(tmp_path.iterdir())


def test_malformed_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("steps = [unclosed\n")
    _one_line_error(runner.invoke(app, ["collect", "--config", str(bad), "--out", str(tmp_path / "o")]),
                    "malformed TOML")
    bad.write_text("stepz = 5\n")
    _one_line_error(runner.invoke(app, ["collect", "--config", str(bad), "--out", str(tmp_path / "o")]),
                    "unknown key 'stepz'")
    bad.write_text("steps = 'many'\n")
    _one_line_error(runner.invoke(app, ["collect", "--config", str(bad), "--out", str(tmp_path / "o")]),
                    "steps must be of type int")
    _one_line_error(runner.invoke(app, ["collect", "--config", str(tmp_path / "missing.toml")]), "not found")


def test_existing_run_is_not_overwritten(tiny_run):
    before = (tiny_run / "manifest.json").read_text()
    result = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--out", str(tiny_run.parent)])
    _one_line_error(result, "exists; pass --resume")
    result = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--out", str(tiny_run.parent), "--resume"])
    assert result.exit_code == 0  # --resume leaves a complete run as it is
    assert (tiny_run / "manifest.json").read_text() == before


def test_a_changed_setting_under_one_name_is_refused_and_named(tmp_path, tiny_run):
    """The same campaign name with another setting in its TOML: the run's folder is refused, naming the setting."""
    shutil.copytree(tiny_run, tmp_path / tiny_run.name)
    before = (tmp_path / tiny_run.name / "manifest.json").read_text()
    edited = tmp_path / "tiny.toml"
    edited.write_text(TINY_TOML.read_text().replace("batch_size = 32", "batch_size = 16"))
    result = runner.invoke(app, ["collect", "--config", str(edited), "--runs", str(tmp_path), "--resume"])
    _one_line_error(result, "learner.batch_size: 32 -> 16")
    assert (tmp_path / tiny_run.name / "manifest.json").read_text() == before


def test_two_budgets_into_one_runs_folder_are_two_runs(tmp_path):
    """``--budget 5`` and then ``--budget 10`` of one policy and seed: two experiments, two run ids, both kept."""
    base = ["collect", "--config", str(TINY_TOML), "--runs", str(tmp_path), "--steps", "40", "--seeds", "1"]
    for budget in ("5", "10"):
        result = runner.invoke(app, [*base, "--budget", budget])
        assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir() if (p / "manifest.json").exists())
    assert names == ["tiny-n40-b10-random-s1", "tiny-n40-b5-random-s1"]
    budgets = {n: json.loads((tmp_path / n / "manifest.json").read_text())["config"]["query"]["budget_pct"] for n in names}
    assert budgets == {"tiny-n40-b10-random-s1": 10.0, "tiny-n40-b5-random-s1": 5.0}


def test_seed_lists_and_ranges():
    from sparq_replay.online.campaign import campaign_from, planned_runs

    assert [s for _, s, _ in planned_runs(campaign_from(TINY_TOML, None, None, (0, 1, 2)))] == [0, 1, 2]
    for bad, fragment in (("3-1", "a <= b"), ("0-2,1", "twice"), ("x", "not a seed"), ("-1", "not a seed")):
        _one_line_error(runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--seeds", bad, "--runs", "nowhere"]),
                        fragment)


def test_other_schema_version_is_refused_on_resume(tmp_path, tiny_run):
    run_dir = tmp_path / tiny_run.name
    run_dir.mkdir()
    data = json.loads((tiny_run / "manifest.json").read_text())
    data.update(schema_version=999, status="interrupted")
    (run_dir / "manifest.json").write_text(json.dumps(data))
    result = runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--out", str(tmp_path), "--resume"])
    _one_line_error(result, "schema version 999")
    assert json.loads((run_dir / "manifest.json").read_text())["schema_version"] == 999


def test_runs_lists_the_tiny_run(tiny_run):
    result = runner.invoke(app, ["runs", "--out", str(tiny_run.parent)], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "tiny-random-s0" in result.output and "complete" in result.output


def test_runs_on_missing_folder(tmp_path):
    _one_line_error(runner.invoke(app, ["runs", "--out", str(tmp_path / "none")]), "no runs folder")
    _one_line_error(runner.invoke(app, ["runs", "--runs", str(tmp_path)]), "no runs in")


def test_the_runs_folder_comes_from_sparq_runs(tiny_run):
    result = runner.invoke(app, ["runs"], env={"SPARQ_RUNS": str(tiny_run.parent), "COLUMNS": "200"})
    assert result.exit_code == 0 and "tiny-random-s0" in result.output


def test_old_spellings_work_with_a_notice(tiny_run):
    done = subprocess.run([*console_script(), "runs", "--out", str(tiny_run.parent)], capture_output=True, text=True,
                          env=script_env())
    assert done.returncode == 0 and "tiny-random-s0" in done.stdout
    assert "note: runs --out is deprecated" in done.stderr and "use --runs" in done.stderr


def test_console_script_runs():
    done = subprocess.run([*console_script(), "--help"], capture_output=True, text=True, env=script_env())
    assert done.returncode == 0 and "collect" in done.stdout


EMPTY_AND_WRONG = {  # command -> the arguments that point it at a folder (the folder's path is appended)
    "runs": ["--runs"], "frontier": ["--runs"], "explain": ["--runs"], "validate": ["--runs"], "ceiling": ["--runs"],
    "table": ["--runs"], "plots": ["--runs"], "check": [], "sql": ["SELECT count(*) FROM steps", "--results",
                                                                   "/nonexistent-results", "--runs"],
}


@pytest.mark.parametrize("kind", ["empty", "wrong"])
@pytest.mark.parametrize("command", sorted(EMPTY_AND_WRONG))
def test_every_command_on_an_empty_and_a_wrong_folder(command, kind, tmp_path):
    """An empty folder, or one that does not exist: one line, exit 2, nothing created."""
    folder = tmp_path / "empty"
    if kind == "empty":
        folder.mkdir()
    else:
        folder = tmp_path / "no-such-folder"
    result = runner.invoke(app, [command, *EMPTY_AND_WRONG[command], str(folder)])
    assert result.exit_code == 2, (command, kind, result.output)
    lines = [ln for ln in result.output.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == (["empty"] if kind == "empty" else [])
    if kind == "empty":
        assert not any(folder.iterdir())


def test_collect_into_a_file_is_one_line(tmp_path):
    file = tmp_path / "a-file"
    file.write_text("not a folder\n")
    _one_line_error(runner.invoke(app, ["collect", "--config", str(TINY_TOML), "--runs", str(file)]), "not a folder")
    assert file.read_text() == "not a folder\n"


def test_version_in_three_spellings():
    from sparq_replay import __version__
    from sparq_replay.cli import app

    runner = CliRunner()
    for args in (["--version"], ["-V"], ["version"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0 and result.output.strip() == f"sparq-replay {__version__}", args


def test_shipped_campaigns_by_name(tmp_path, monkeypatch):
    from sparq_replay.cli import app
    from sparq_replay.config import ConfigError, campaign_path, load_campaign

    listed = CliRunner().invoke(app, ["campaigns"])
    assert listed.exit_code == 0
    names = [line.split()[0] for line in listed.output.splitlines()]
    assert {"quick", "paper"} <= set(names) and all("steps" in line for line in listed.output.splitlines())
    monkeypatch.chdir(tmp_path)  # not the repository: no campaigns/ folder here
    assert load_campaign("quick").name == "quick" and load_campaign("paper").steps == 50_000
    assert load_campaign("campaigns/quick.toml").name == "quick"  # the README's path, outside the repository
    own = tmp_path / "mine.toml"
    own.write_text('name = "mine"\nsteps = 10\n')
    assert campaign_path(own) == own and load_campaign(own).name == "mine"
    with pytest.raises(ConfigError, match="no campaign file or shipped campaign 'quik'"):
        load_campaign("quik")
    bad = CliRunner().invoke(app, ["collect", "--config", "quik", "--runs", str(tmp_path / "r")])
    assert bad.exit_code == 2 and "shipped: " in bad.output and "Traceback" not in bad.output
    assert not (tmp_path / "r").exists()


def _main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """The console script's entry point in this process: (exit code, standard error)."""
    from sparq_replay.cli.app import main

    with pytest.raises(SystemExit) as done:
        main(argv)
    return int(done.value.code or 0), capsys.readouterr().err


def test_a_bug_shows_its_traceback_and_the_tools_errors_are_one_line(tiny_frontier, monkeypatch, capsys):
    """A ValueError deep below a command (here in reading a frontier for Table 1, under the command's error guard) is a bug:
    its traceback, a line saying so, exit 1. The tool's own errors stay one line with exit 2, naming the flag."""
    import sparq_replay.report.paper as paper

    folder = tiny_frontier[0] / "frontier-tiny"

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("injected deep in a command")

    monkeypatch.setattr(paper, "frontier_for_table", broken)
    code, err = _main(["table", "--frontier", str(folder)], capsys)
    assert code == 1
    assert "Traceback (most recent call last)" in err and "ValueError: injected deep in a command" in err
    assert "in frontier_table" in err  # the frames show where it happened
    assert err.strip().splitlines()[-1].startswith("bug: this is a bug in sparq-replay")
    monkeypatch.undo()
    code, err = _main(["frontier", "--online", "--design", "fixed", "--spending", "pocock", "--log", str(folder)],
                      capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: ") and "Traceback" not in err


def test_the_library_names_settings_and_the_command_line_its_flags():
    """A library error names the setting in backticks; the command line's wording names its flag."""
    from sparq_replay.errors import InputError, flag
    from sparq_replay.stats.group_sequential import DesignError, GroupDesign

    with pytest.raises(DesignError) as raised:
        GroupDesign(looks=(3, 6), spending="sometimes")
    assert str(raised.value).startswith("`spending` must be one of")
    assert raised.value.worded(flag).startswith("--spending must be one of")
    err = InputError("must be >= 1, got 0", setting="max_seeds")
    assert str(err) == "max_seeds: must be >= 1, got 0" and err.worded(flag) == "--max-seeds: must be >= 1, got 0"


def test_the_frontiers_replay_choices_are_the_modes_that_are_not_diagnostics():
    from sparq_replay.replay.terms import FrontierReplay, ReplayMode

    assert [m.value for m in FrontierReplay] == [m.value for m in ReplayMode if not m.diagnostic]
