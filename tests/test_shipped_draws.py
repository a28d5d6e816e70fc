"""The package's shipped attempt draws are taken only once this machine makes a sample of them again."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from sparq_replay.attempts import draws as draws_module
from sparq_replay.attempts import draws as shipped
from sparq_replay.attempts.draws import AttemptCacheWarning, Draws, physics_draws
from sparq_replay.config import load_campaign

N, SEED = 40, 7


@pytest.fixture()
def env():
    return load_campaign("quick").env


def _same(a: Draws, b: Draws) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(Draws))


def _count_simulated(monkeypatch) -> list[int]:
    """The rows each physics simulation call was given (a wrapper around the real simulation, to count what a
    command simulates; the physics itself runs)."""
    calls: list[int] = []
    real = draws_module.simulate

    def counted(env_config, cube, action, target=None):
        calls.append(len(cube))
        return real(env_config, cube, action, target)

    monkeypatch.setattr(draws_module, "simulate", counted)
    return calls


def test_shipped_draws_are_taken_after_a_sample_is_made_here_again(env, tmp_path, monkeypatch):
    made_here = physics_draws(env, N, SEED, folder=tmp_path / "shipped")  # what the package would ship
    monkeypatch.setattr(shipped, "SHIPPED", tmp_path / "shipped")
    monkeypatch.setattr(shipped, "SAMPLE", 8)
    calls = _count_simulated(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AttemptCacheWarning)
        got = physics_draws(env, N, SEED, folder=tmp_path / "cache")
    assert _same(got, made_here) and calls == [8]  # 8 sampled, not 40 drawn
    assert _same(Draws.load(tmp_path / "cache" / (tmp_path / "shipped").glob("*.npz").__next__().name), made_here)


def test_a_shipped_set_this_machine_does_not_make_is_said_and_drawn_here(env, tmp_path, monkeypatch):
    made_here = physics_draws(env, N, SEED, folder=tmp_path / "shipped")
    (path,) = (tmp_path / "shipped").glob("*.npz")
    rest = made_here.rest.copy()
    rest[::5, 0] += 1e-9  # another machine's physics: a resting pose a little elsewhere (a valid, recorded file)
    dataclasses.replace(made_here, rest=rest).save(path)
    monkeypatch.setattr(shipped, "SHIPPED", tmp_path / "shipped")
    with pytest.warns(AttemptCacheWarning, match="otherwise; drawing the whole set here"):
        got = physics_draws(env, N, SEED, folder=tmp_path / "cache")
    assert _same(got, made_here)
