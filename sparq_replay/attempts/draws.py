"""Physics attempts drawn once per physics and cached on disk, content-addressed.

An attempt starts from the env's pristine snapshot with the cube placed at its committed pose
(``PickCubeEnv._begin_attempt``), so its physical outcome — success, where the tool closed, the cube's resting pose —
is a function of the cube's pose (x, y, yaw) and the action only: not of the episode, the attempt index or the aim
point (those enter the reward and the observation, which the chain computes exactly). Of the env config, only
:data:`PHYSICS_FIELDS` change it; the cache key is those fields, what else the draws depend on (PyBullet's version
for the physics, numpy's for the inputs' generator, the machine's architecture; not torch or MKL, which no draw
touches) and :data:`DRAWS_VERSION`.

The cache is trusted as a log is: each file is written atomically with a checksum record beside it
(``<file>.json``: its size and BLAKE2b digest), under a lock, so that two commands drawing the same set at once
draw it once (the second waits, then reads). A file that does not match its record, has none, or does not load
is moved aside (``<file>.corrupt-<time>``) with a one-line :class:`AttemptCacheWarning` and drawn again;
:func:`check_cache` is what ``sparq-replay check`` runs over it. Draws the package ships (``shipped/``) are taken into
the cache only once this machine has made a sample of them again, bit for bit (:func:`take_shipped`).

Where the draws fall (a choice, with its reason): the cube uniform over the spawn box widened by 2 cm (a knocked
cube rests outside it), its yaw 0 in 40 % of draws (every first attempt) and uniform in [−45°, 45°) otherwise
(a knocked cube's yaw; the cube is symmetric under quarter turns); the action aimed at the cube's centre plus a
Gaussian offset of sd 3 cm per axis in 75 % of draws — success falls from 0.98 to 0.12 between 1.5 and 5 cm of
offset and every failure inside 5 cm knocks the cube, so that is where the model must be dense — and uniform over
the action box in 25 % (a learner's early, far proposals, which leave the cube where it was).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import platform
import shutil
import time
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sparq_replay.cluster.pool import LocalPool, TaskPool
from sparq_replay.config import EnvConfig
from sparq_replay.log import lock
from sparq_replay.log.atomic import atomic_path, write_json
from sparq_replay.log.integrity import digest
from sparq_replay.sim.task import SPAWN_X, SPAWN_Y, to_normalised

DRAWS_VERSION = 2
"""2: files carry a checksum record, and the key numpy's version and the machine's architecture."""
PHYSICS_FIELDS = ("phase_steps",)
"""The env config's fields an attempt's physics depends on (the others change rewards, observations or cubes)."""
MARGIN_M = 0.02
NEAR_SD_M = 0.03
NEAR_SHARE = 0.75
FLAT_YAW_SHARE = 0.4


def cache_root() -> Path:
    """Where draws are cached: ``$SPARQ_CACHE/attempts`` (default ``~/.cache/sparq-replay/attempts``)."""
    return Path(os.environ.get("SPARQ_CACHE", Path.home() / ".cache" / "sparq-replay")) / "attempts"


def physics_key(env: EnvConfig) -> str:
    """The content address of an env config's physics: its physics fields, PyBullet's version, the draws'."""
    from importlib.metadata import version

    fields = {name: getattr(env, name) for name in PHYSICS_FIELDS}
    if env.task != "cube":  # another task's physics (the cube's key, and its shipped draws, stay as they were)
        fields["task"] = env.task
    if env.task == "objects":  # the objects drawn from: the set without the broken ones
        from sparq_replay.sim.objects import broken

        fields["left_out"] = list(broken())
    text = json.dumps({"fields": fields, "pybullet": version("pybullet"), "numpy": np.__version__,
                       "machine": platform.machine(), "draws": DRAWS_VERSION}, sort_keys=True)
    return hashlib.blake2b(text.encode(), digest_size=8).hexdigest()


class AttemptCacheWarning(UserWarning):
    """A cached draws file was unusable (corrupt, cut short, unrecorded) and is drawn again."""


@dataclass(frozen=True)
class Draws:
    """Physics attempts: the cube's pose before (x, y, yaw), the action (normalised), and what physics gave."""

    cube: np.ndarray
    """[n, 3] (m, m, rad)."""
    action: np.ndarray
    """[n, 2], normalised, as executed."""
    success: np.ndarray
    """[n] bool."""
    tcp: np.ndarray
    """[n, 2]: where the tool centre point closed (m): the next aim point."""
    rest: np.ndarray
    """[n, 3]: the cube's resting pose after the attempt (m, m, rad)."""
    target: np.ndarray | None = None
    """[n] int: which object, for a task of many (the objects task); None for the cube."""
    shape: np.ndarray | None = None
    """[n, 5]: the object's footprint where it rested before the attempt (``sim.objects.footprint``); None for the
    cube."""

    def __len__(self) -> int:
        return len(self.success)

    def _arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}

    def subset(self, index: np.ndarray) -> Draws:
        return Draws(**{name: a[index] for name, a in self._arrays().items()})

    @classmethod
    def concat(cls, parts: list[Draws]) -> Draws:
        return cls(**{name: np.concatenate([p._arrays()[name] for p in parts]) for name in parts[0]._arrays()})

    def to_bytes(self) -> bytes:
        sink = io.BytesIO()
        np.savez(sink, **self._arrays())  # a cube's draws hold the five arrays they always held
        return sink.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> Draws:
        with np.load(io.BytesIO(data)) as arrays:
            return cls(**{f.name: arrays[f.name] for f in dataclasses.fields(cls) if f.name in arrays.files})

    def save(self, path: Path) -> None:
        """Write the draws atomically, then their checksum record (its presence marks the file whole)."""
        data = self.to_bytes()
        with atomic_path(path) as tmp:
            tmp.write_bytes(data)
        write_json(record_path(path), {"bytes": len(data), "blake2b": digest(data), "draws": len(self)})

    @classmethod
    def load(cls, path: Path) -> Draws:
        """The draws of a cache file verified against its record; :class:`CacheFileError` if they are not whole."""
        data = path.read_bytes()
        try:
            record = json.loads(record_path(path).read_text())
        except FileNotFoundError:
            raise CacheFileError("no checksum record beside it (cut short, or written before records)",
                                 unrecorded=True) from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise CacheFileError(f"its checksum record is unreadable ({err})") from None
        if not isinstance(record, dict) or record.get("bytes") != len(data) or record.get("blake2b") != digest(data):
            raise CacheFileError("its bytes do not match its checksum record")
        try:
            return cls.from_bytes(data)
        except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as err:
            raise CacheFileError(f"it does not load ({err})") from None


class CacheFileError(Exception):
    """A cached draws file is not whole, or not known to be (the reason in one line); the cache moves it aside and
    draws again."""

    def __init__(self, message: str, unrecorded: bool = False) -> None:
        super().__init__(message)
        self.unrecorded = unrecorded
        """No record at all (an older release's file, or one cut short): unverified rather than corrupt."""


def record_path(path: Path) -> Path:
    """The checksum record of a cached draws file."""
    return path.with_name(path.name + ".json")


def _cached(path: Path) -> Draws | None:
    """The draws cached at ``path``; None if there are none, or if they are not whole (then moved aside, with a
    one-line warning)."""
    if not path.exists():
        return None
    try:
        return Draws.load(path)
    except CacheFileError as err:
        aside = path.with_name(f"{path.name}.corrupt-{time.strftime('%Y%m%dT%H%M%S')}")
        path.replace(aside)
        record_path(path).unlink(missing_ok=True)
        warnings.warn(f"attempt draws {path} are unusable ({err}): moved aside to {aside.name}; drawing them again",
                      AttemptCacheWarning, stacklevel=3)
        return None


@dataclass(frozen=True)
class CacheReport:
    """What :func:`check_cache` found: files verified, one line per corrupt one, and the unrecorded ones (an older
    release's, or cut short before their record: never read, drawn again when needed)."""

    files: int
    problems: list[str]
    unrecorded: list[str]


def check_cache(folder: Path | None = None) -> CacheReport:
    """Every cached draws file under ``folder`` (default :func:`cache_root`) verified against its record."""
    folder = Path(folder) if folder is not None else cache_root()
    problems, unrecorded, files = [], [], 0
    for path in sorted(folder.glob("*.npz")) if folder.is_dir() else []:
        files += 1
        try:
            Draws.load(path)
        except CacheFileError as err:
            (unrecorded if err.unrecorded else problems).append(
                f"{path}: {err}; the next command that needs it moves it aside and draws it again")
    return CacheReport(files, problems, unrecorded)


def draw_inputs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The cube poses and actions of ``n`` draws (the design of the module docstring), from ``seed`` only."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA77E]))
    x = rng.uniform(SPAWN_X[0] - MARGIN_M, SPAWN_X[1] + MARGIN_M, n)
    y = rng.uniform(SPAWN_Y[0] - MARGIN_M, SPAWN_Y[1] + MARGIN_M, n)
    yaw = np.where(rng.random(n) < FLAT_YAW_SHARE, 0.0, rng.uniform(-math.pi / 4, math.pi / 4, n))
    return np.stack([x, y, yaw], axis=1), _aimed_actions(rng, x, y)


def _aimed_actions(rng: np.random.Generator, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    n = len(x)
    near = rng.random(n) < NEAR_SHARE
    offset = rng.normal(0.0, NEAR_SD_M, (n, 2))
    aimed = np.stack([to_normalised(cx + dx, cy + dy) for cx, cy, (dx, dy) in zip(x, y, offset, strict=True)])
    far = rng.uniform(-1.0, 1.0, (n, 2))
    return np.where(near[:, None], aimed, far).astype(np.float32)


def task_inputs(env_config: EnvConfig, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The inputs of ``n`` draws of ``env_config``'s task: the cube's (:func:`draw_inputs`, no targets), or, for the
    objects task, a training object each (uniform over them), its centroid where a cube may rest and its yaw
    uniform over the turn (an episode's object is turned so), the actions as the cube's."""
    if env_config.task == "cube":
        return (*draw_inputs(n, seed), None)
    if env_config.task != "objects":
        raise ValueError(f"task {env_config.task!r} has no attempt draws")
    from sparq_replay.sim.objects import object_ids

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xA77E, 1000]))
    ids = np.array(object_ids(0))
    target = ids[rng.integers(0, len(ids), n)]
    x = rng.uniform(SPAWN_X[0] - MARGIN_M, SPAWN_X[1] + MARGIN_M, n)
    y = rng.uniform(SPAWN_Y[0] - MARGIN_M, SPAWN_Y[1] + MARGIN_M, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    return np.stack([x, y, yaw], axis=1), _aimed_actions(rng, x, y), target


def simulate(env_config: EnvConfig, cube: np.ndarray, action: np.ndarray,
             target: np.ndarray | None = None) -> Draws:
    """Each (cube, action[, target]) attempted in PyBullet from a first-attempt state (the outcome does not depend
    on it), the objects in order of their ids (each loaded once; an attempt's outcome is a function of its state
    and action, whatever came before it)."""
    from sparq_replay.sim.env import AttemptState, as_executed
    from sparq_replay.sim.tasks import make_env

    env = make_env(env_config, 0.7)
    ids = np.full(len(cube), -1) if target is None else np.asarray(target)
    order = np.argsort(ids, kind="stable")
    outs, shapes = [None] * len(cube), [None] * len(cube)
    try:
        for i in order:
            state = AttemptState(0, 0, (float(cube[i, 0]), float(cube[i, 1]), float(cube[i, 2])), env.home,
                                 int(ids[i]))
            outs[i] = env.attempt_from(state, as_executed(action[i]))
            shapes[i] = env.attempt_shape(state)
    finally:
        env.close()
    return Draws(cube.astype(np.float64), action.astype(np.float32), np.array([o.success for o in outs]),
                 np.array([o.aim for o in outs], dtype=np.float64),
                 np.array([o.cube_pose for o in outs], dtype=np.float64),
                 None if target is None else ids.astype(np.int64),
                 None if target is None else np.array(shapes, dtype=np.float64))


def _simulate_part(env_config: EnvConfig, cube: np.ndarray, action: np.ndarray,
                   target: np.ndarray | None) -> Draws:
    import torch

    torch.set_num_threads(1)
    return simulate(env_config, cube, action, target)


def physics_draws(env_config: EnvConfig, n: int, seed: int = 0, pool: TaskPool | None = None,
                  folder: Path | None = None) -> Draws:
    """``n`` physics draws for ``env_config``'s physics from ``seed``: read from the cache, or taken from the
    package's shipped draws once a sample of them is made here again (:func:`take_shipped`), or simulated (on
    ``pool``'s slots, default here) and cached. The same arguments give the same draws on any machine of the same
    numerics, however many slots made them."""
    folder = Path(folder) if folder is not None else cache_root()
    path = folder / f"{physics_key(env_config)}-n{n}-s{seed}.npz"
    folder.mkdir(parents=True, exist_ok=True)
    with lock.waiting(folder / f".{path.name}.lock"):  # a second command drawing the same set waits, then reads
        if (got := _cached(path)) is not None:
            return got
        if (got := take_shipped(path, env_config, n, seed)) is not None:  # the package's, once a sample is remade
            return got
        cube, action, target = task_inputs(env_config, n, seed)
        pool = pool or LocalPool(1)
        # the objects task's parts by object, so that each object is loaded in one process only
        index = np.arange(n) if target is None else np.argsort(target, kind="stable")
        parts = np.array_split(index, max(1, min(pool.slots * 4, n // 50)))
        done: dict[int, Draws] = {}
        pool.map(_simulate_part, [(env_config, cube[p], action[p], None if target is None else target[p])
                                  for p in parts], done.__setitem__)
        draws = Draws.concat([done[i] for i in range(len(parts))]).subset(np.argsort(index, kind="stable"))
        draws.save(path)
        return draws


# -- the package's shipped draws ---------------------------------------------------------------------------------
# A newcomer's first chain front would spend about 95 s (2 cores) drawing what every machine of the same physics draws
# bit for bit. The package ships the shipped campaigns' draws under the cache's own names (so a file is looked for
# only where PyBullet's and numpy's versions and the architecture are the ones it was drawn with); before one is
# taken, this machine simulates SAMPLE of its draws again, spread over the set, and every value must be equal: a
# floating-point difference in the physics shows in the resting pose of nearly every attempt.
SHIPPED = Path(__file__).with_name("shipped")
"""Where the package keeps its draws."""
SAMPLE = 100
"""The draws of a shipped set simulated again before it is taken."""


def differing(draws: Draws, env_config: EnvConfig, n: int, seed: int, sample: int | None = None) -> int:
    """How many of ``sample`` (default :data:`SAMPLE`) draws spread over ``draws`` this machine makes otherwise
    (inputs or outcome)."""
    sample = SAMPLE if sample is None else sample
    cube, action, target = task_inputs(env_config, n, seed)
    index = np.unique(np.linspace(0, n - 1, min(sample, n)).round().astype(int))
    here = simulate(env_config, cube[index], action[index], None if target is None else target[index])
    ours = draws.subset(index)
    same = np.ones(len(index), dtype=bool)
    for name in ("cube", "action", "success", "tcp", "rest"):
        a, b = getattr(ours, name), getattr(here, name)
        same &= (a.reshape(len(index), -1) == b.reshape(len(index), -1)).all(axis=1)
    return int((~same).sum())


def take_shipped(path: Path, env_config: EnvConfig, n: int, seed: int, shipped: Path | None = None) -> Draws | None:
    """Copy the shipped draws of ``path``'s name (and their record) to ``path`` if the package has them whole and
    this machine makes a sample of them again, and return them; None otherwise (a sample that differs is said in
    one line)."""
    source = Path(SHIPPED if shipped is None else shipped) / path.name
    if not source.exists():
        return None
    try:
        draws = Draws.load(source)
    except CacheFileError as err:
        warnings.warn(f"the shipped attempt draws {source.name} are unusable ({err}); drawing them here",
                      AttemptCacheWarning, stacklevel=3)
        return None
    off = differing(draws, env_config, n, seed)
    if off:
        warnings.warn(f"this machine's physics makes {off} of {min(SAMPLE, n)} sampled draws of the shipped set "
                      f"{source.name} otherwise; drawing the whole set here", AttemptCacheWarning, stacklevel=3)
        return None
    for src, dst in ((source, path), (record_path(source), record_path(path))):  # the record last: then it is whole
        with atomic_path(dst) as tmp:
            shutil.copyfile(src, tmp)
    return draws
