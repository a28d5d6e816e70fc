"""One writer per folder: an advisory ``fcntl`` lock, held for as long as a command writes there.

The lock is a file beside what it guards (a run's ``<out>/.<run>.lock``, a results folder's ``.lock`` inside it);
the kernel drops it when the holding process ends, however it ends, so a lock left by a killed process never
blocks the next run. Within one process a folder locked twice (e.g. the explainer adding cells to the frontier
folder it reads) shares the one lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from sparq_replay.errors import SparqError


class FolderLockedError(SparqError):
    """Another process is writing the folder."""


_held: dict[str, tuple[int, int]] = {}
"""lock file -> (descriptor, holders in this process)."""


def acquire(lock_file: Path, what: str) -> None:
    """Take the lock or raise :class:`FolderLockedError` at once (never waits)."""
    key = str(Path(lock_file).resolve())
    if key in _held:
        fd, n = _held[key]
        _held[key] = (fd, n + 1)
        return
    Path(lock_file).parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(key, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise FolderLockedError(f"{what} is being written by another sparq-replay process (pid {holder}); wait for "
                                "it to finish or stop it") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    _held[key] = (fd, 1)


def release(lock_file: Path) -> None:
    key = str(Path(lock_file).resolve())
    if key not in _held:
        return
    fd, n = _held[key]
    if n > 1:
        _held[key] = (fd, n - 1)
        return
    del _held[key]
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


@contextlib.contextmanager
def locked(lock_file: Path, what: str) -> Iterator[None]:
    """Hold the lock for the block."""
    acquire(lock_file, what)
    try:
        yield
    finally:
        release(lock_file)


@contextlib.contextmanager
def waiting(lock_file: Path) -> Iterator[None]:
    """Hold an exclusive lock for the block, waiting for another process that holds it (a shared cache's writer:
    what it makes, the waiter then reads)."""
    Path(lock_file).parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def run_lock(out: Path, run_id: str) -> Path:
    """The lock file of run ``run_id`` under ``out`` (beside the run folder, so --force can replace the folder)."""
    return Path(out) / f".{run_id}.lock"


def folder_lock(folder: Path) -> Path:
    """The lock file of a results folder."""
    return Path(folder) / ".lock"
