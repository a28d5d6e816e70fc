"""``export --minari``: a dense log as a Minari dataset that ``minari.load_dataset`` reads back with the log's
episode count, step count and returns, and a behaviour-cloning fit on it (the docs' example, at a tiny size)."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app

warnings.filterwarnings("ignore", module="minari")


@pytest.fixture(scope="module")
def dataset(tiny_run, tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    result = CliRunner().invoke(app, ["export", "--minari", str(tiny_run), "--out", str(root)], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    return root, result.output


def test_the_dataset_reads_back_with_the_logs_counts_and_returns(dataset, tiny_run, monkeypatch):
    import minari

    from sparq_replay.log.reader import open_run

    root, output = dataset
    assert "minari.load_dataset" in output
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    ds = minari.load_dataset(f"sparq_replay/CubePick/{tiny_run.name}-v0")
    steps = open_run(tiny_run).read("steps").sort_by("step").to_pydict()
    oracle = np.asarray(steps["executed"]) == "oracle"
    reward = np.where(oracle, steps["oracle_reward"], steps["learner_reward"])
    assert ds.total_steps == len(steps["step"]) and ds.total_episodes == len(set(steps["episode"]))
    episodes = list(ds.iterate_episodes())
    assert sum(len(e.actions) for e in episodes) == len(steps["step"])
    assert sum(float(e.rewards.sum()) for e in episodes) == pytest.approx(float(reward.sum()), rel=1e-12)
    assert int(sum(np.sum(e.infos["queried"]) for e in episodes)) == int(np.sum(steps["queried"]))
    first = episodes[0]
    assert first.observations.shape == (len(first.actions) + 1, 2)
    assert np.allclose(first.observations[0], [steps["obs_x"][0], steps["obs_y"][0]])
    assert "BLAKE2b" in ds.storage.metadata["description"] and ds.spec.env_spec.id == "sparq_replay/CubePick-v0"
    again = CliRunner().invoke(app, ["export", "--minari", str(tiny_run), "--out", str(root)])
    assert again.exit_code == 2 and "exists" in again.output  # nothing is overwritten


def test_behaviour_cloning_from_the_dataset(dataset, tiny_run, monkeypatch):
    """The docs' example (docs/analysis.md, "As a Minari dataset"): least squares from observations to the
    teacher's answers on the steps it answered."""
    import minari

    root, _ = dataset
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    ds = minari.load_dataset(f"sparq_replay/CubePick/{tiny_run.name}-v0")
    obs, target = [], []
    for ep in ds.iterate_episodes():
        answered = ~np.asarray(ep.infos["teacher_abstained"][1:], dtype=bool)
        obs.append(ep.observations[:-1][answered])
        target.append(np.asarray(ep.infos["teacher_action"])[1:][answered])
    x, y = np.concatenate(obs), np.concatenate(target)
    design = np.hstack([x, np.ones((len(x), 1))])
    weights, *_ = np.linalg.lstsq(design, y, rcond=None)
    error = np.abs(design @ weights - y).mean()
    assert len(x) > 100 and error < 0.1  # the scripted teacher aims at the cube: nearly linear in the observation
    assert os.environ["MINARI_DATASETS_PATH"] == str(root)


def test_the_default_relative_out_from_another_working_folder(tiny_run, tmp_path):
    """The documented call, ``export --minari runs/X`` with its default ``--out`` (a relative results/minari):
    Minari's Arrow storage joined the relative path twice and the export failed after a traceback, exit 0."""
    import subprocess
    import sys

    import minari

    work = tmp_path / "work"
    (work / "runs").mkdir(parents=True)
    os.symlink(tiny_run, work / "runs" / tiny_run.name)
    exe = os.path.join(os.path.dirname(sys.executable), "sparq-replay")
    done = subprocess.run([exe, "export", "--minari", f"runs/{tiny_run.name}"], cwd=work, capture_output=True,
                          text=True, env={**os.environ, "COLUMNS": "300"})
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stdout + done.stderr
    os.environ["MINARI_DATASETS_PATH"] = str(work / "results" / "minari")
    try:
        ds = minari.load_dataset(f"sparq_replay/CubePick/{tiny_run.name}-v0")
        assert ds.total_steps > 0 and sum(len(e.actions) for e in ds.iterate_episodes()) == ds.total_steps
    finally:
        del os.environ["MINARI_DATASETS_PATH"]
