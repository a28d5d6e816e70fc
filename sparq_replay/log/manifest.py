"""The run manifest: schema version, full config, package versions, seed, status and row counts.

``manifest.json`` sits at the top of each run directory and is rewritten atomically at every change.
Status is ``running`` while a process writes the run, ``interrupted`` after Ctrl-C (a killed process leaves
``running``: :func:`is_resumable` treats both alike), ``paused`` when asked to stop at a checkpoint (``tune``'s
rungs), ``complete`` when the last step is compacted.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from sparq_replay import faults
from sparq_replay.errors import SparqError
from sparq_replay.log.atomic import write_json
from sparq_replay.log.schema import READABLE_VERSIONS, SCHEMA_VERSION

MANIFEST = "manifest.json"
PACKAGES = ("sparq-replay", "pybullet", "stable-baselines3", "torch", "gymnasium", "numpy", "pyarrow", "duckdb")


class ManifestError(SparqError):
    """A run directory's manifest is missing, unreadable or of another schema version."""


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide a run's numbers."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def now() -> str:
    """UTC timestamp, ISO 8601."""
    return datetime.now(UTC).isoformat(timespec="seconds")


@dataclass
class Manifest:
    """The mutable record of one run; :meth:`save` writes it atomically."""

    run_id: str
    policy: str
    seed: int
    steps_target: int
    config: dict[str, Any]
    status: str = "running"
    steps_done: int = 0
    rows: dict[str, int] = field(default_factory=dict)
    files: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Every committed Parquet file (path relative to the run) -> its bytes, rows and BLAKE2b digest."""
    budget: int = 0
    """The hard budget B as a count of queries (``budget_queries`` in the code; ``budget`` is the file's key)."""
    schema_version: int = SCHEMA_VERSION
    packages: dict[str, str] = field(default_factory=package_versions)
    platform: dict[str, Any] = field(default_factory=dict)
    """What decided the run's numbers beside its seed (``numerics.platform``: the CPU, MKL's branch, ATen's vector
    width, threads, versions); empty for a run made before it was recorded, or a derived log."""
    source: dict[str, Any] = field(default_factory=dict)
    """A derived log's origin (``sparq-replay relabel``: the source log and answer table, by digest); empty for a
    collected run."""
    created: str = field(default_factory=now)
    updated: str = field(default_factory=now)

    def save(self, run_dir: Path) -> None:
        """Write ``manifest.json`` atomically."""
        self.updated = now()
        faults.point("manifest")
        write_json(Path(run_dir) / MANIFEST, self.__dict__)

    @classmethod
    def load(cls, run_dir: Path) -> Manifest:
        """Read and check a manifest; raises :class:`ManifestError` in one line."""
        path = Path(run_dir) / MANIFEST
        if not path.exists():
            raise ManifestError(f"{run_dir} is not a run directory (no {MANIFEST})")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise ManifestError(f"corrupt manifest {path}: {err}") from err
        version = data.get("schema_version")
        if version not in READABLE_VERSIONS:
            raise ManifestError(f"{run_dir} has log schema version {version}; this sparq-replay reads "
                                f"{', '.join(map(str, READABLE_VERSIONS))}")
        try:
            return cls(**data)
        except TypeError as err:
            raise ManifestError(f"corrupt manifest {path}: {err}") from err

    def is_resumable(self) -> bool:
        """A run that stopped before its last step (interrupted, paused, or killed while running)."""
        return self.status in ("running", "interrupted", "paused")
