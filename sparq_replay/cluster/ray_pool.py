"""Ray as a :class:`~sparq_replay.cluster.pool.TaskPool`: the same tasks as on this machine, on a cluster.

``--ray local`` starts a one-node cluster in this process (on the loopback address, this machine's cores),
``--ray auto`` joins the cluster ``ray start`` runs here, ``--ray HOST:PORT`` (or ``ray://HOST:PORT``) a remote one.
An address is probed with a plain TCP connection first, so an unreachable cluster is a one-line error within
:data:`CONNECT_TIMEOUT` seconds (Ray itself waits minutes). Tasks are retried by Ray when their worker dies
(``max_retries``); an error raised by the task itself is not retried (it would fail again the same way). Results
come back to the driver, which writes them; a log goes into the object store once (:meth:`RayPool.share`).

Ray is optional: ``pip install -e ".[ray]"`` (part of ``.[dev]``).
"""

from __future__ import annotations

import logging
import os
import socket
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from sparq_replay.cluster.pool import POLL, LocalPool, TaskPool
from sparq_replay.errors import SparqError

R = TypeVar("R")
EXTRA = 'pip install -e ".[ray]"'
#: Seconds to wait for a cluster's address to answer.
CONNECT_TIMEOUT = 10.0
#: Retries of a task whose worker process died (a lost node, an out-of-memory kill, a SIGKILL).
MAX_RETRIES = 3
#: URI schemes of object stores: the run writer needs atomic renames and file locks, which they lack.
URI_SCHEMES = ("s3://", "gs://", "gcs://", "hdfs://", "abfs://", "az://", "file://")


class ClusterError(SparqError):
    """A cluster that cannot be used: Ray missing, an address that does not answer, a folder nodes do not share."""


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ClusterError(f"`ray` needs Ray, an optional extra of sparq-replay: {EXTRA}") from None
    return ray


def _bootstrap(address: str) -> str:
    """HOST:PORT that ``address`` ('auto', 'HOST:PORT' or 'ray://HOST:PORT') names."""
    if address == "auto":
        from ray._private.services import canonicalize_bootstrap_address

        try:
            found = canonicalize_bootstrap_address("auto")
        except ConnectionError:
            found = None
        if not found:
            raise ClusterError("`ray` auto: no Ray cluster is running on this machine (start one with "
                               "`ray start --head`, or use `ray` local)")
        return found
    host_port = address.removeprefix("ray://")
    host, _, port = host_port.rpartition(":")
    if not host or not port.isdigit():
        raise ClusterError(f"`ray` {address!r}: expected 'local', 'auto', HOST:PORT or ray://HOST:PORT")
    return host_port


def probe(host_port: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Raise :class:`ClusterError` unless HOST:PORT accepts a TCP connection within ``timeout`` seconds."""
    host, _, port = host_port.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ClusterError(f"cannot reach a Ray cluster at {host_port} within {timeout:g} s "
                           f"({err.strerror or type(err).__name__})") from None


class RayPool:
    """Tasks on a Ray cluster, ``cpus_per_task`` cores each (the tasks run as many torch threads)."""

    def __init__(self, cpus_per_task: int = 1, max_retries: int = MAX_RETRIES) -> None:
        if cpus_per_task < 1:
            raise ClusterError(f"`ray_cpus_per_task` must be >= 1, got {cpus_per_task}")
        ray = _ray()
        total = int(ray.cluster_resources().get("CPU", 0))
        if total < cpus_per_task:
            raise ClusterError(f"the cluster has {total} CPUs, fewer than `ray_cpus_per_task` {cpus_per_task}")
        self.cpus_per_task, self.max_retries = cpus_per_task, max_retries
        self.slots = total // cpus_per_task
        self.nodes = [n for n in ray.nodes() if n.get("Alive")]
        self.remote = True
        self._shared: dict[str, Any] = {}

    def map(self, fn: Callable[..., R], tasks: Sequence[tuple[Any, ...]], on_done: Callable[[int, R], None],
            on_idle: Callable[[], None] | None = None) -> None:
        ray = _ray()
        remote = ray.remote(num_cpus=self.cpus_per_task, max_retries=self.max_retries, retry_exceptions=False)(fn)
        pending = {remote.remote(*args): i for i, args in enumerate(tasks)}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL)
                if on_idle:
                    on_idle()
                for ref in ready:
                    i = pending.pop(ref)
                    on_done(i, ray.get(ref))
        except BaseException:
            for ref in pending:  # Ctrl-C or a failed task: stop the rest; what finished is already written
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # a task that ended meanwhile cannot be cancelled
                    pass
            raise

    def share(self, path: Path, load: Callable[[Path], Any]) -> Any:
        key = str(Path(path).resolve())
        if key not in self._shared:  # one copy in the object store, whatever the number of tasks
            self._shared[key] = _ray().put(load(Path(path)))
        return self._shared[key]

    @contextmanager
    def progress_queue(self) -> Iterator[Any]:
        from ray.util.queue import Queue

        q = Queue()
        try:
            yield q
        finally:
            q.shutdown()

    def require_shared(self, folder: Path | str) -> None:
        """Refuse ``folder`` unless every node of the cluster sees it (tasks write there by its path)."""
        text = str(folder)
        if text.startswith(URI_SCHEMES):
            raise ClusterError(f"`out` {text}: object-store URIs are not supported (a run needs atomic renames and "
                               "file locks); use a folder on a filesystem every node mounts (NFS, Lustre, CephFS)")
        folder = Path(folder).resolve()
        folder.mkdir(parents=True, exist_ok=True)
        token = folder / f".sparq-replay-shared-{uuid.uuid4().hex}"
        token.write_text("")
        try:
            from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

            ray = _ray()
            check = ray.remote(num_cpus=0)(_sees)
            refs = [check.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False))
                    .remote(str(token)) for n in self.nodes]
            blind = [n["NodeManagerAddress"] for n, seen in zip(self.nodes, ray.get(refs), strict=True) if not seen]
        finally:
            token.unlink(missing_ok=True)
        if blind:
            raise ClusterError(f"`out` {folder} is not shared: node(s) {', '.join(blind)} do not see it; use a folder "
                               "on a filesystem every node mounts at the same path")


def _sees(path: str) -> bool:
    return Path(path).exists()


@contextmanager
def connect(address: str, cpus_per_task: int = 1, timeout: float = CONNECT_TIMEOUT) -> Iterator[RayPool]:
    """A :class:`RayPool` on the cluster at ``address``; a cluster this started (``local``) is stopped after. When
    this process is already connected (``ray.init`` by the caller), that connection is used and left open."""
    ray = _ray()
    joined = ray.is_initialized()
    host_port = None
    if address != "local" and not (joined and address == "auto"):
        host_port = _bootstrap(address)
        probe(host_port, timeout)
    if joined:
        yield RayPool(cpus_per_task)
        return
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no report home: this machine has no internet
    quiet = {"logging_level": logging.WARNING, "log_to_driver": False, "include_dashboard": False}
    if host_port is None:
        ray.init(num_cpus=os.cpu_count() or 1, _node_ip_address="127.0.0.1", **quiet)
    else:
        try:
            ray.init(address=address if address.startswith("ray://") else host_port, **quiet)
        except ConnectionError as err:
            raise ClusterError(f"cannot join the Ray cluster at {host_port}: {str(err).splitlines()[0]}") from None
    try:
        yield RayPool(cpus_per_task)
    finally:
        ray.shutdown()


@contextmanager
def pool_for(jobs: int, ray: str | None = None, cpus_per_task: int = 1) -> Iterator[TaskPool]:
    """The pool of the command line: ``jobs`` local processes (0: one per core), or the Ray cluster ``ray``."""
    if ray is None:
        pool = LocalPool(jobs or os.cpu_count() or 1)
        try:
            yield pool
        finally:
            pool.close()
        return
    with connect(ray, cpus_per_task) as pool:
        yield pool
