"""A dense log as a Minari dataset (Farama's standard for offline RL data), Arrow backend.

The executed branch is the dataset's episodes: observations (one more than the steps, the last the executed
branch's next observation), actions, rewards, terminations and truncations, exactly as the log holds them. The step
infos carry what makes a dense log more than a replay buffer: the counterfactual branch (the branch that did not
run: its action, reward, success and next observation), the gate's decision (``queried``), which branch ran
(``oracle_executed``), the teacher's answer and whether it abstained, and the effective reward the learner trained
on (``reward_eff`` = r + lambda f - c q; the episodes' rewards are the environment's r). The dataset's
description names the log by its manifest digest, and its env spec is ``sparq_replay/CubePick-v0`` with the log's env table, so
``dataset.recover_environment()`` builds the same task. A run cut by its step budget ends its last episode
truncated (``run_cut`` in the infos says so).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from sparq_replay.config import to_dict
from sparq_replay.errors import SparqError
from sparq_replay.replay.stream import load_replay_log


class ExportError(SparqError):
    """A dataset that cannot be written (its folder exists, an id Minari refuses)."""


@contextmanager
def _datasets_root(root: Path) -> Any:
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


@contextmanager
def _removed_unless_complete(target: Path) -> Any:
    """``target`` (which did not exist) is removed if the block raises: no half-written dataset blocks a retry."""
    try:
        yield
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)
        raise


def dataset_id(run_id: str, task: str = "cube") -> str:
    """The Minari id of a log: ``sparq_replay/CubePick/<run id>-v0`` for the cube, ``sparq_replay/ObjectsPick/…``
    for the objects task (another task: ``Task_<its name>``)."""
    name = {"cube": "CubePick", "objects": "ObjectsPick"}.get(task) or "Task_" + re.sub(r"[^A-Za-z0-9_]+", "_", task)
    return f"sparq_replay/{name}/{run_id.replace('.', '_')}-v0"


def _episode_buffers(log: Any) -> list[Any]:
    from minari.data_collector import EpisodeBuffer

    steps = log.run.read("steps").sort_by("step")
    queried = np.asarray(steps.column("queried").to_pylist(), dtype=bool)
    steps_eff = np.asarray(steps.column("reward_eff").to_pylist(), dtype=np.float64)
    oracle_ran = np.asarray(steps.column("executed").to_pylist()) == "oracle"
    ran, other = log.oracle, log.learner
    pick = {name: np.where(oracle_ran[:, None] if getattr(ran, name).ndim == 2 else oracle_ran,
                           getattr(ran, name), getattr(other, name))
            for name in ("action", "reward", "success", "terminated", "truncated", "next_obs")}
    alt = {name: np.where(oracle_ran[:, None] if getattr(ran, name).ndim == 2 else oracle_ran,
                          getattr(other, name), getattr(ran, name))
           for name in ("action", "reward", "success", "next_obs")}
    buffers = []
    for k, ep in enumerate(np.unique(log.episode)):
        idx = np.flatnonzero(log.episode == ep)
        last = idx[-1]
        cut = not (pick["terminated"][last] or pick["truncated"][last])

        def with_reset(values: np.ndarray, fill: Any, idx: np.ndarray = idx) -> np.ndarray:
            first = np.full((1, *values.shape[1:]), fill, dtype=values.dtype)
            return np.concatenate([first, values[idx]])

        infos = {"queried": with_reset(queried, False), "oracle_executed": with_reset(oracle_ran, False),
                 "teacher_abstained": with_reset(log.abstained, False),
                 "teacher_action": with_reset(log.oracle.action.astype(np.float32), 0.0),
                 "counterfactual_action": with_reset(alt["action"].astype(np.float32), 0.0),
                 "counterfactual_reward": with_reset(alt["reward"].astype(np.float64), 0.0),
                 "counterfactual_success": with_reset(alt["success"].astype(bool), False),
                 "counterfactual_next_obs": with_reset(alt["next_obs"].astype(np.float32), 0.0),
                 "success": with_reset(pick["success"].astype(bool), False),
                 "reward_eff": with_reset(steps_eff, 0.0),
                 "log_step": with_reset(np.arange(len(log.obs), dtype=np.int64), -1),
                 "run_cut": np.concatenate([np.zeros(len(idx), dtype=bool), [cut]])}
        # One-dimensional infos go as lists: minari 0.5.4's Arrow storage writes a 1-d array's shape as '' and
        # cannot read it back (its _decode_info calls int(b'')); lists take its other, working path.
        infos = {k: v.tolist() if v.ndim == 1 else v for k, v in infos.items()}
        truncations = pick["truncated"][idx].astype(bool).copy()
        truncations[-1] |= cut
        buffers.append(EpisodeBuffer(
            id=k, observations=np.concatenate([log.obs[idx], pick["next_obs"][last:last + 1]]).astype(np.float32),
            actions=pick["action"][idx].astype(np.float32), rewards=pick["reward"][idx].astype(np.float64).tolist(),
            terminations=pick["terminated"][idx].astype(bool).tolist(), truncations=truncations.tolist(),
            infos=infos))
    return buffers


def export_minari(run_dir: Path, root: Path) -> Path:
    """Write the log at ``run_dir`` as a Minari dataset under ``root`` (the datasets folder); returns the
    dataset's folder. Refuses to replace one that exists; a dataset that fails half-written is removed (it did
    not exist before). ``root`` may be relative: Minari's Arrow storage joins a relative path twice, so it gets
    the absolute one."""
    import gymnasium
    import minari

    from sparq_replay.sim.env import ENV_ID

    log = load_replay_log(Path(run_dir))
    manifest = log.run.manifest
    ds_id = dataset_id(manifest.run_id, log.config.env.task)
    root = Path(root).resolve()
    target = root / ds_id
    if target.exists():
        raise ExportError(f"{target} exists; choose another `out` (nothing is overwritten)")
    digest = hashlib.blake2b((Path(run_dir) / "manifest.json").read_bytes(), digest_size=16).hexdigest()
    env_table = to_dict(log.config.env)
    spec = gymnasium.envs.registration.EnvSpec(ENV_ID, entry_point="sparq_replay.sim.tasks:make_task_env",
                                               kwargs={"env": env_table, "gamma": log.config.learner.gamma})
    space = gymnasium.spaces.Box(-1.0, 1.0, shape=(log.obs.shape[1],), dtype=np.float32)
    with _datasets_root(root), _removed_unless_complete(target):
        minari.create_dataset_from_buffers(
            dataset_id=ds_id, buffer=_episode_buffers(log), env=spec,
            observation_space=space, action_space=gymnasium.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
            algorithm_name=f"SAC (stable-baselines3) with the {manifest.policy} query gate, teacher consulted at "
                           "every step (sparq-replay collect)",
            description=(f"sparq-replay dense log {manifest.run_id}: manifest BLAKE2b-128 {digest}, "
                         f"{manifest.steps_done} steps, policy {manifest.policy}, seed {manifest.seed}, schema "
                         f"version {manifest.schema_version}. Episodes: the executed branch; step infos: the "
                         "counterfactual branch, the gate's decision, the teacher's answer."),
            data_format="arrow", author="sparq-replay", author_email="(none: a local export)",
            code_permalink="https://pypi.org/project/sparq-replay/")
    return target
