"""Shared fixtures: one tiny real log, collected once per test run and read by many tests."""

from __future__ import annotations

import dataclasses
import fcntl
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from sparq_replay.config import CampaignConfig, load_campaign

DATA = Path(__file__).parent / "data"
TINY_TOML = DATA / "tiny.toml"
SHORT_TOML = DATA / "short.toml"


def tiny_config(**changes: object) -> CampaignConfig:
    """The tiny campaign of ``tests/data/tiny.toml``, with field overrides."""
    return dataclasses.replace(load_campaign(TINY_TOML), **changes)


def console_script() -> list[str]:
    """The installed ``sparq-replay`` console script beside this interpreter."""
    script = Path(sys.executable).with_name("sparq-replay")
    assert script.exists(), f"console script missing: {script}"
    return [str(script)]


def rows_of(table: object) -> list[tuple]:
    """Rows with NaN made comparable (Arrow's ``equals`` holds NaN != NaN)."""
    import math

    def norm(v: object) -> object:
        return "NaN" if isinstance(v, float) and math.isnan(v) else v

    return [tuple(norm(v) for v in row.values()) for row in table.to_pylist()]  # type: ignore[attr-defined]


def tables_without_wall_time(run_dir: Path) -> tuple[list[tuple], ...]:
    """A run's steps (without their wall time), episodes and evals, as comparable rows."""
    from sparq_replay.log.reader import open_run

    run = open_run(run_dir)
    steps = run.read("steps").drop_columns(["wall_time"]).sort_by("step")
    return rows_of(steps), rows_of(run.read("episodes").sort_by("episode")), rows_of(run.read("evals").sort_by("step"))


def script_env() -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def made_once(tmp_path_factory: pytest.TempPathFactory, name: str, make: Callable[[Path], Path]) -> Path:
    """``make(folder)``'s result, made once per test run: under pytest-xdist by the first worker that asks, while
    the others wait on a file lock and then read it (the xdist docs' recipe: the workers' base folders share a
    parent). Without xdist it is simply made. What is made here is read, never written, by the tests."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        return make(tmp_path_factory.mktemp(name))
    root = tmp_path_factory.getbasetemp().parent
    done = root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # released when the file closes
        if not done.exists():
            made = make(root / name)
            done.write_text(str(made))
    return Path(done.read_text())


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `random` run of 240 steps (budget 30 %, p = 0.5, so the budget cap binds)."""
    from sparq_replay.online.collect import collect_run

    return made_once(tmp_path_factory, "runs-random", lambda out: out / collect_run(out, tiny_config(), "random", 0).run_id)


@pytest.fixture(scope="session")
def tiny_no_oracle_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `no_oracle` run of 240 steps: the replay engine's base log in the tests."""
    from sparq_replay.online.collect import collect_run

    return made_once(tmp_path_factory, "runs-no-oracle",
                     lambda out: out / collect_run(out, tiny_config(), "no_oracle", 0).run_id)


def short_config(**changes: object) -> CampaignConfig:
    """The short campaign of ``tests/data/short.toml`` (the tiny one at 80 steps), with field overrides."""
    return dataclasses.replace(load_campaign(SHORT_TOML), **changes).validate()


@pytest.fixture(scope="session")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `random` run of the short campaign: what a short collect killed and resumed must equal."""
    from sparq_replay.online.collect import collect_run

    return made_once(tmp_path_factory, "runs-short-random",
                     lambda out: out / collect_run(out, short_config(), "random", 0).run_id)


@pytest.fixture(scope="session")
def short_no_oracle_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `no_oracle` run of :func:`short_config` (80 steps), for tests whose work scales with the log
    (online runs of its settings, a study's screen)."""
    from sparq_replay.online.collect import collect_run

    return made_once(tmp_path_factory, "runs-short",
                     lambda out: out / collect_run(out, short_config(policies=("no_oracle",)), "no_oracle", 0).run_id)


@pytest.fixture(scope="session")
def tiny_frontier(tiny_no_oracle_run: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """Every registered policy at 5 % and 20 % of the tiny no_oracle log, one seed: (results folder, store).

    Its cells are made once per test run; each worker gets its own copy of the folder, since a store holds its
    folder's lock while it lives and the explainer adds cells to the frontier folder it reads."""
    from sparq_replay.querying import REGISTRY
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_frontier
    from sparq_replay.replay.runner import LocalRunner
    from sparq_replay.replay.stream import load_replay_log

    log = load_replay_log(tiny_no_oracle_run)
    plan = FrontierPlan(str(tiny_no_oracle_run), (5.0, 20.0), tuple(REGISTRY), (0,), curve_points=1, eval_episodes=3)

    def make(out: Path) -> Path:
        run_frontier(FrontierStore(out / "frontier-tiny", plan, log), LocalRunner(2))
        return out

    results = tmp_path_factory.mktemp("results")
    shutil.copytree(made_once(tmp_path_factory, "frontier-tiny", make) / "frontier-tiny", results / "frontier-tiny",
                    ignore=shutil.ignore_patterns(".lock"))
    store = FrontierStore(results / "frontier-tiny", plan, log)
    run_frontier(store, LocalRunner(2))  # every cell finished: the tables are assembled in the copy
    return results, store



def one_logged_random_cell(run_dir: Path, out: Path) -> dict:
    """``frontier --replay logged`` of random at 10 %, one seed and one small evaluation, on a log of any task:
    the cell's frontier row (the command must succeed)."""
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from sparq_replay.cli import app

    result = CliRunner().invoke(app, ["frontier", "--log", str(run_dir), "--budgets", "10", "--policy", "random",
                                      "--n-seeds", "1", "--out", str(out), "--jobs", "1", "--curve-points", "1",
                                      "--eval-episodes", "3", "--replay", "logged"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    (row,) = pq.read_table(out / "frontier.parquet").to_pylist()
    return row
