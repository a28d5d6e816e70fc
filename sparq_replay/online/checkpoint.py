"""Checkpoints of an online run: SB3 model, replay buffer, gate, oracle and every RNG state.

A checkpoint is a folder written whole under a temp name and swapped in by rename, so ``checkpoint/`` is
always either the previous complete checkpoint or the new one. Checkpoints are taken at episode boundaries,
right after a chunk is flushed: resuming from one re-creates exactly the process state at that step.
"""

from __future__ import annotations

import os
import pickle
import random
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sparq_replay import faults
from sparq_replay.log.atomic import fsync_dir

CHECKPOINT = "checkpoint"


@dataclass
class SessionState:
    """Everything beyond SB3's own files that a resumed run needs."""

    steps_done: int
    next_episode: int
    wall_offset: float
    extra: dict[str, Any]
    rng: dict[str, Any]


def capture_rng(model: Any) -> dict[str, Any]:
    """The global RNGs SB3 draws from (torch for the actor, numpy for buffer sampling) and the action space's."""
    return {
        "torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def restore_rng(model: Any, state: dict[str, Any]) -> None:
    """Undo the reseeding that ``SAC.load`` does, back to the checkpoint's RNG states."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def save(run_dir: Path, model: Any, state: SessionState) -> None:
    """Write a checkpoint folder atomically (write aside, then swap by rename)."""
    run_dir = Path(run_dir)
    staging = run_dir / f".{CHECKPOINT}.new"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    model.save(staging / "model.zip")
    model.save_replay_buffer(staging / "replay_buffer.pkl")
    with open(staging / "session.pkl", "wb") as fh:
        pickle.dump(state, fh)
        fh.flush()
        os.fsync(fh.fileno())
    final = run_dir / CHECKPOINT
    retired = run_dir / f".{CHECKPOINT}.old"
    shutil.rmtree(retired, ignore_errors=True)
    if final.exists():
        final.rename(retired)
    faults.point("checkpoint-mid-swap")
    staging.rename(final)
    fsync_dir(run_dir)
    shutil.rmtree(retired, ignore_errors=True)


def discard_staging(run_dir: Path) -> None:
    """Remove a checkpoint that was being written when the run stopped (the previous one stays)."""
    shutil.rmtree(Path(run_dir) / f".{CHECKPOINT}.new", ignore_errors=True)


def recover(run_dir: Path) -> Path | None:
    """The checkpoint folder to resume from, repairing a swap that a crash cut short; None if there is none."""
    run_dir = Path(run_dir)
    final, retired = run_dir / CHECKPOINT, run_dir / f".{CHECKPOINT}.old"
    if not final.exists() and retired.exists():
        retired.rename(final)
    shutil.rmtree(run_dir / f".{CHECKPOINT}.new", ignore_errors=True)
    return final if (final / "session.pkl").exists() else None


#: Modules of 0.1's flat layout, moved into wings by the third pass: a checkpoint pickled before the move names
#: its classes by the old paths, and resumes under the new ones.
MOVED_MODULES = {
    **{f"sparq_replay.{m}": f"sparq_replay.stats.{m}" for m in ("sequential", "aggregate", "metrics")},
    "sparq_replay.stats": "sparq_replay.stats.intervals",
    **{f"sparq_replay.{m}": f"sparq_replay.online.{m}" for m in ("collect", "checkpoint", "step_log", "campaign")},
    "sparq_replay.online": "sparq_replay.online.runs", "sparq_replay.online_frontier": "sparq_replay.online.frontier",
    "sparq_replay.gated_sac": "sparq_replay.learners.gated_sac",
    "sparq_replay.oracle": "sparq_replay.sim.oracle", "sparq_replay.evaluate": "sparq_replay.sim.evaluate",
    **{f"sparq_replay.{m}": f"sparq_replay.report.{m}" for m in ("tables", "charts", "paper", "export", "summary",
                                                                 "cohorts")},
    "sparq_replay.report": "sparq_replay.report.writer",
    "sparq_replay.pool": "sparq_replay.cluster.pool", "sparq_replay.cluster": "sparq_replay.cluster.ray_pool",
}


class _Unpickler(pickle.Unpickler):
    """Reads a checkpoint of this version or of one before the modules moved (:data:`MOVED_MODULES`)."""

    def find_class(self, module: str, name: str) -> Any:
        moved = MOVED_MODULES.get(module, module)
        if moved != module:
            try:
                return super().find_class(moved, name)
            except (AttributeError, ModuleNotFoundError):  # a package of the same name that holds it after all
                pass
        return super().find_class(module, name)


def load_state(folder: Path) -> SessionState:
    """The session state of a checkpoint folder (also one written before the modules moved into wings)."""
    with open(Path(folder) / "session.pkl", "rb") as fh:
        return _Unpickler(fh).load()
