"""The attempt model measured against physics attempts it never saw (draws of another seed).

* success: the share of held-out attempts whose sampled success is physics', overall and within 1 cm of the
  grasp boundary (the closing offset at which physics' success share crosses one half, found from the held-out
  draws); the same for the majority call (probability > 0.5);
* calibration: the Brier score of the probability, and the expected calibration error over ten bins;
* the closing point (the next aim, and so the distance the shaping reads): its error in mm;
* the resting pose after a failure: whether the cube was moved (more than 1 mm), and the sampled position's error
  where it was (a knocked cube's pose is close to chaotic: a sample, not a prediction).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sparq_replay.attempts.draws import Draws, physics_draws, physics_key
from sparq_replay.attempts.model import NEIGHBOURS, AttemptModel
from sparq_replay.cluster.pool import TaskPool
from sparq_replay.config import EnvConfig
from sparq_replay.errors import InputError

MOVED_M = 1e-3
BOUNDARY_BAND_M = 0.01
#: Held-out physics draws (of seed 1) the model is measured on by default.
HELD_OUT_DRAWS = 3_000


@dataclass(frozen=True)
class ModelAccuracy:
    """How the model did on held-out physics draws (the module docstring's measures)."""

    fitted: int
    held_out: int
    success_share: float
    sampled_accuracy: float
    majority_accuracy: float
    boundary_m: float
    boundary_attempts: int
    boundary_sampled_accuracy: float
    boundary_majority_accuracy: float
    brier: float
    calibration_error: float
    tcp_error_mm_mean: float
    tcp_error_mm_p95: float
    moved_agreement: float
    moved_position_error_mm_median: float


def boundary_offset(offset: np.ndarray, success: np.ndarray) -> float:
    """The closing offset (m) at which the success share of attempts crosses one half (2 mm bins)."""
    edges = np.arange(0.0, 0.10 + 1e-9, 0.002)
    which = np.digitize(offset, edges) - 1
    shares = np.array([success[which == b].mean() if (which == b).any() else np.nan for b in range(len(edges) - 1)])
    below = np.flatnonzero(np.nan_to_num(shares, nan=1.0) < 0.5)
    return float(edges[below[0]]) if len(below) else float("nan")


def calibration_error(probability: np.ndarray, outcome: np.ndarray, bins: int = 10) -> float:
    """Expected calibration error: the attempts' share-weighted |mean probability - success share| per bin."""
    which = np.minimum((probability * bins).astype(int), bins - 1)
    total = 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            total += m.mean() * abs(probability[m].mean() - outcome[m].mean())
    return float(total)


def measure(model: AttemptModel, held_out: Draws, seed: int = 0) -> ModelAccuracy:
    """The measures of the module docstring on ``held_out`` (draws the model was not fitted on). Rows whose
    closing point or resting pose physics did not record (NaN: a log's last attempt of an episode) count for
    success only."""
    rng = np.random.default_rng(seed)
    got = model.sample(held_out.cube, held_out.action, rng, held_out.shape)
    truth = held_out.success
    known = np.isfinite(held_out.tcp).all(axis=1)
    offset = np.hypot(*(np.where(known[:, None], held_out.tcp, got.tcp) - held_out.cube[:, :2]).T)
    edge = boundary_offset(offset, truth)
    band = np.abs(offset - edge) < BOUNDARY_BAND_M
    majority = got.probability > 0.5
    tcp_err = 1000 * np.hypot(*(got.tcp[known] - held_out.tcp[known]).T)
    rested = np.isfinite(held_out.rest).all(axis=1)
    failed = ~truth & ~got.success & rested
    moved = np.hypot(*(np.nan_to_num(held_out.rest[:, :2]) - held_out.cube[:, :2]).T) > MOVED_M
    moved_model = np.hypot(*(got.rest[:, :2] - held_out.cube[:, :2]).T) > MOVED_M
    both_moved = failed & moved & moved_model
    nan = float("nan")
    return ModelAccuracy(
        fitted=len(model.draws), held_out=len(held_out), success_share=float(truth.mean()),
        sampled_accuracy=float((got.success == truth).mean()), majority_accuracy=float((majority == truth).mean()),
        boundary_m=edge, boundary_attempts=int(band.sum()),
        boundary_sampled_accuracy=float((got.success[band] == truth[band]).mean()) if band.any() else nan,
        boundary_majority_accuracy=float((majority[band] == truth[band]).mean()) if band.any() else nan,
        brier=float(np.mean((got.probability - truth) ** 2)),
        calibration_error=calibration_error(got.probability, truth),
        tcp_error_mm_mean=float(tcp_err.mean()) if len(tcp_err) else nan,
        tcp_error_mm_p95=float(np.percentile(tcp_err, 95)) if len(tcp_err) else nan,
        moved_agreement=float((moved[failed] == moved_model[failed]).mean()) if failed.any() else nan,
        moved_position_error_mm_median=float(np.median(1000 * np.hypot(
            *(got.rest[both_moved, :2] - held_out.rest[both_moved, :2]).T))) if both_moved.any() else nan)


@dataclass(frozen=True)
class PhysicsMeasured:
    """One physics (a content address of :func:`~sparq_replay.attempts.draws.physics_key`), the campaigns that
    share it, and the model's accuracy on it."""

    key: str
    campaigns: tuple[str, ...]
    phase_steps: int
    accuracy: ModelAccuracy


def measure_campaigns(campaigns: dict[str, EnvConfig], draws: int, held_out: int, pool: TaskPool | None = None,
                      folder: Path | None = None) -> list[PhysicsMeasured]:
    """The attempt model of each distinct physics among ``campaigns`` (name -> env config), fitted on ``draws``
    physics draws of seed 0 and measured on ``held_out`` draws of seed 1 (both cached)."""
    if draws < NEIGHBOURS or held_out < 1:
        raise InputError(f"`draws` must be at least {NEIGHBOURS} and `held_out` at least 1, got {draws} and {held_out}")
    by_key: dict[str, list[str]] = {}
    for name, env in campaigns.items():
        by_key.setdefault(physics_key(env), []).append(name)
    out = []
    for key, names in by_key.items():
        env = campaigns[names[0]]
        model = AttemptModel(physics_draws(env, draws, 0, pool, folder))
        out.append(PhysicsMeasured(key, tuple(names), env.phase_steps,
                                   measure(model, physics_draws(env, held_out, 1, pool, folder))))
    return out
