"""The task seam: what a task is to the rest of the tool, the registry of tasks, and ``module:Class`` for a user's.

A task is a name, a one-line summary and the env it builds from an env table (:class:`~sparq_replay.config.
EnvConfig`, whose ``task`` field names it). Every command reaches its env through :func:`make_env`, so a task
plugs in without a command knowing it: collect, the logged and resimulated replays, the held-out evaluation, the
counterfactual branch and the teacher all call the env's methods below and nothing else of it.

The env a task builds is a gymnasium env with the exact state snapshot and restore the counterfactual branch needs
(:class:`TaskEnv`): ``state()`` the state the next attempt starts from, ``attempt_from(state, action)`` an
attempt simulated from any such state with the env's own left as it was, ``observe_state(state)`` what the
learner sees there, ``cube_xy()`` the point the scripted oracle aims at (its privileged ground truth). An episode's
target is a function of (seed, episode, stream) only, as the cube's is, so that a log's target sequence is
known from its seed and episode index.

The chain replay stands in for an attempt's physics with the attempt model, which is fitted on one task's draws
(``attempts/``): a task says whether it has one (:attr:`Task.attempt_model`); without it, ``--replay chain`` is
refused at plan time in one line.

Tasks come from :data:`BUILT_IN`, from installed packages' entry points of the group ``sparq_replay.tasks``
(``name = "module:Class"``), or from a ``module:Class`` path given as the name (docs/task.md).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from sparq_replay.config import EnvConfig
from sparq_replay.errors import SparqError

ENTRY_POINTS = "sparq_replay.tasks"
"""The entry point group an installed package registers its tasks in."""
DEFAULT_TASK = "cube"


class TaskError(SparqError):
    """A task name is unknown, or a ``module:Class`` does not load or is not a task."""


@runtime_checkable
class TaskEnv(Protocol):
    """What the tool asks of a task's env, beyond gymnasium's ``reset``, ``step``, ``close`` and spaces."""

    def state(self) -> Any:
        """The state the next attempt starts from (episode, attempt index, target pose, aim point)."""
        ...

    def attempt_from(self, state: Any, action: np.ndarray) -> Any:
        """An attempt of ``action`` simulated from ``state``, the env's own state left as it was."""
        ...

    def observe_state(self, state: Any) -> np.ndarray:
        """What the learner sees before an attempt from ``state``."""
        ...

    def cube_xy(self) -> tuple[float, float]:
        """The point the scripted oracle aims at (m, world frame): its privileged ground truth."""
        ...


class Task(Protocol):
    """A task: its name, what it is in a line, its env, and whether the chain's attempt model serves it."""

    name: ClassVar[str]
    summary: ClassVar[str]
    attempt_model: ClassVar[bool]
    """Whether the chain replay's attempt model is fitted on this task's physics (else the chain is refused)."""
    state_in_log: ClassVar[bool]
    """Whether the log's pre-attempt columns (episode, attempt, the target's x, y, yaw, the aim point) are the
    whole state an attempt starts from, so that the resimulated replays can simulate it again (else refused)."""

    def make_env(self, config: EnvConfig, gamma: float, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> TaskEnv:
        """The env of ``config``: its targets from ``seed`` (or ``cube_seed``, whatever seed ``reset`` is given)
        in ``stream`` (0 training, 1 the held-out set), its shaping with the learner's ``gamma``."""
        ...


class CubePick:
    """The paper's task: a UR5 picks one cube per episode, the scripted oracle aims at its true centre."""

    name: ClassVar[str] = "cube"
    summary: ClassVar[str] = "a UR5 picks one 5 cm cube per episode (the paper's task); the oracle is always right"
    attempt_model: ClassVar[bool] = True
    state_in_log: ClassVar[bool] = True

    def make_env(self, config: EnvConfig, gamma: float, seed: int = 0, stream: int = 0,
                 cube_seed: int | None = None) -> TaskEnv:
        from sparq_replay.sim.env import PickCubeEnv

        return PickCubeEnv(config, gamma=gamma, seed=seed, stream=stream, cube_seed=cube_seed)


def _objects() -> Task:
    from sparq_replay.sim.objects_env import DiverseObjects

    return DiverseObjects()


BUILT_IN: dict[str, Callable[[], Task]] = {"cube": CubePick, "objects": _objects}


@dataclass(frozen=True)
class TaskEntry:
    """One task a user can name, and where it comes from."""

    name: str
    summary: str
    source: str
    """'built in', the entry point's package, or the module:Class path."""
    attempt_model: bool


def _installed() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINTS)}


def _checked(obj: Any, name: str) -> Task:
    task = obj() if inspect.isclass(obj) else obj
    missing = [a for a in ("name", "summary", "attempt_model", "make_env") if not hasattr(task, a)]  # state_in_log is optional
    if missing or not callable(getattr(task, "make_env", None)):
        raise TaskError(f"{name!r} is not a task: it lacks {', '.join(missing) or 'a callable make_env'} "
                        "(docs/task.md, a task of your own)")
    return task


def resolve_task(name: str) -> Task:
    """The task of a built-in name, an installed entry point's name, or a ``module:Class`` path."""
    if name in BUILT_IN:
        return BUILT_IN[name]()
    installed = _installed()
    if name in installed:
        try:
            return _checked(installed[name].load(), name)
        except TaskError:
            raise
        except Exception as err:  # an installed package's module failing to load is its own failure
            raise TaskError(f"cannot load task {name!r} ({installed[name].value}): {err}") from err
    if ":" not in name:
        raise TaskError(f"unknown task {name!r} (known: {', '.join([*BUILT_IN, *installed])}; or module:Class)")
    module_name, _, attr = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:  # any import failure is the user's module failing to load
        raise TaskError(f"cannot import {module_name!r} for task {name!r}: {err}") from err
    if not hasattr(module, attr):
        raise TaskError(f"module {module_name!r} has no {attr!r}")
    return _checked(getattr(module, attr), name)


def make_env(config: EnvConfig, gamma: float, seed: int = 0, stream: int = 0, cube_seed: int | None = None) -> TaskEnv:
    """The env of ``config``'s task (``config.task``): the one way every command builds one."""
    return resolve_task(config.task).make_env(config, gamma, seed=seed, stream=stream, cube_seed=cube_seed)


def states_whole(task: Task) -> bool:
    """Whether a log of ``task`` holds the whole state an attempt starts from (:attr:`Task.state_in_log`; a task
    without the attribute: yes), so that an attempt can be simulated again from a logged step."""
    return bool(getattr(task, "state_in_log", True))


def episode_targets(config: EnvConfig, seed: int, episodes: np.ndarray) -> np.ndarray | None:
    """Each episode's target for a task of many (its ``targets(seed, episodes)``, from the targets' seed), None
    for a task of one (the cube, or a task without the method)."""
    targets = getattr(resolve_task(config.task), "targets", None)
    return None if targets is None else np.asarray(targets(seed, np.asarray(episodes)), dtype=np.int64)


def make_task_env(campaign: str | None = None, env: dict[str, Any] | EnvConfig | None = None, seed: int = 0,
                  cube_seed: int | None = None, gamma: float | None = None) -> TaskEnv:
    """A task's env as ``gymnasium.make(ENV_ID, ...)`` builds it: the env table of a campaign (a shipped name such
    as 'quick' or 'objects', or a TOML path) and/or an ``env`` table's fields over it (e.g. ``{"task":
    "objects"}``); ``gamma`` is the learner's, which the distance shaping uses (default: the campaign's)."""
    from sparq_replay.sim.env import env_table

    config, discount = env_table(campaign, env, gamma)
    return make_env(config, discount, seed=seed, cube_seed=cube_seed)


def tasks() -> list[TaskEntry]:
    """Every task a user can name without a path: the built-in ones, then the installed ones."""
    out = [TaskEntry(t.name, t.summary, "built in", t.attempt_model) for t in (f() for f in BUILT_IN.values())]
    for name, ep in sorted(_installed().items()):
        try:
            task = resolve_task(name)
            out.append(TaskEntry(name, task.summary, f"{ep.value} ({ep.dist.name if ep.dist else 'installed'})",
                                 task.attempt_model))
        except TaskError as err:
            out.append(TaskEntry(name, f"does not load: {err}", ep.value, False))
    return out
