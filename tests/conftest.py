"""Shared fixtures: one tiny real log, collected once per test session and read by many tests."""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import pytest

from sparq_replay.config import CampaignConfig, load_campaign

DATA = Path(__file__).parent / "data"
TINY_TOML = DATA / "tiny.toml"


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


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `random` run of 240 steps (budget 30 %, p = 0.5, so the budget cap binds)."""
    from sparq_replay.online.collect import collect_run

    out = tmp_path_factory.mktemp("runs")
    manifest = collect_run(out, tiny_config(), "random", 0)
    return out / manifest.run_id


@pytest.fixture(scope="session")
def tiny_no_oracle_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete `no_oracle` run of 240 steps: the replay engine's base log in the tests."""
    from sparq_replay.online.collect import collect_run

    out = tmp_path_factory.mktemp("runs")
    manifest = collect_run(out, tiny_config(), "no_oracle", 0)
    return out / manifest.run_id


@pytest.fixture(scope="session")
def tiny_frontier(tiny_no_oracle_run: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """Every registered policy at 5 % and 20 % of the tiny no_oracle log, one seed: (results folder, store)."""
    from sparq_replay.querying import REGISTRY
    from sparq_replay.replay.frontier import FrontierPlan, FrontierStore, run_frontier
    from sparq_replay.replay.runner import LocalRunner
    from sparq_replay.replay.stream import load_replay_log

    log = load_replay_log(tiny_no_oracle_run)
    plan = FrontierPlan(str(tiny_no_oracle_run), (5.0, 20.0), tuple(REGISTRY), (0,), curve_points=1, eval_episodes=3)
    results = tmp_path_factory.mktemp("results")
    store = FrontierStore(results / "frontier-tiny", plan, log)
    run_frontier(store, LocalRunner(2))
    return results, store
