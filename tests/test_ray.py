"""Ray: cells and online runs on a real local Ray cluster give exactly what the local pool gives.

The cluster is real (``ray.init(num_cpus=2)`` on the loopback address, stopped at the end of the module); the
CLI test starts its own with ``--ray local``. The one fake here is ``sys.modules['ray'] = None``, which is how
Python reports a package that is not installed -- the only way to test the missing-extra message with Ray in
the environment.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sparq_replay.cluster.ray_pool import EXTRA, ClusterError, RayPool, connect
from sparq_replay.faults import ENV
from sparq_replay.log.check import check_paths
from sparq_replay.online.campaign import run_campaign
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.runner import LocalRunner, PoolRunner

from .conftest import console_script, script_env, tables_without_wall_time, tiny_config

ray = pytest.importorskip("ray")


def _rows(results: dict[str, dict]) -> dict[str, dict]:
    return {k: {c: v for c, v in row.items() if c != "wall_time"} for k, row in results.items()}


@pytest.fixture(scope="module")
def cluster():
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def cells(tiny_no_oracle_run):
    log = str(tiny_no_oracle_run.resolve())
    return [CellSpec(p, 10.0, s, log, curve_points=1, eval_episodes=3) for p in ("random", "sparq") for s in (0, 1)]


@pytest.fixture(scope="module")
def local_rows(cells):
    found: dict[str, dict] = {}
    LocalRunner(1).run(cells, lambda spec, result: found.__setitem__(spec.cell_id, result.row))
    return _rows(found)


def _killer(pattern: bytes, killed: list[int], stop: threading.Event) -> None:
    """SIGKILL the first process whose command line starts with ``pattern`` (a Ray worker running a task)."""
    while not stop.is_set() and not killed:
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if cmd.startswith(pattern):
                os.kill(int(pid), signal.SIGKILL)
                killed.append(int(pid))
                return
        time.sleep(0.05)


def test_cells_on_ray_equal_the_local_ones_even_when_a_worker_is_killed(cluster, cells, local_rows):
    with connect("auto") as pool:  # this process is connected already: the pool uses that connection
        assert isinstance(pool, RayPool) and pool.slots == 2
        found: dict[str, dict] = {}
        killed: list[int] = []
        stop = threading.Event()
        thread = threading.Thread(target=_killer, args=(b"ray::_walk", killed, stop), daemon=True)
        thread.start()
        try:
            PoolRunner(pool).run(cells, lambda spec, result: found.__setitem__(spec.cell_id, result.row))
        finally:
            stop.set()
            thread.join()
    assert killed, "no worker was running a walk to kill"
    assert _rows(found) == local_rows  # the killed walk was retried by Ray, and the same seeds gave the same cells


def test_shared_input_goes_into_the_object_store_once(cluster, cells):
    pool = RayPool()
    loads: list[Path] = []

    def load(path: Path) -> str:
        loads.append(path)
        return "the log"

    refs = {pool.share(Path(cells[0].log), load) for _ in range(3)}
    assert len(refs) == 1 and len(loads) == 1 and ray.get(refs.pop()) == "the log"


def test_online_runs_on_ray_write_the_same_log_as_collect_here(cluster, tiny_run, tmp_path):
    with connect("auto") as pool:
        manifests = run_campaign(tiny_config(policies=("random",), seeds=(0,)), tmp_path, pool=pool)
    assert [m.status for m in manifests] == ["complete"]
    assert tables_without_wall_time(tmp_path / manifests[0].run_id) == tables_without_wall_time(tiny_run)


def test_a_folder_is_checked_to_be_shared_and_uris_are_refused(cluster, tmp_path):
    pool = RayPool()
    pool.require_shared(tmp_path / "out")  # one node on this machine: it sees the folder
    assert not list((tmp_path / "out").iterdir())  # the probe file is gone
    with pytest.raises(ClusterError, match="object-store URIs are not supported"):
        pool.require_shared("s3://bucket/runs")
    with pytest.raises(ClusterError, match="fewer than `ray_cpus_per_task`"):
        RayPool(cpus_per_task=3)


def test_an_unreachable_cluster_is_refused_quickly():
    t0 = time.perf_counter()
    with pytest.raises(ClusterError, match=r"cannot reach a Ray cluster at 127\.0\.0\.1:1 within"), connect("127.0.0.1:1"):
        pass
    assert time.perf_counter() - t0 < 30  # bounded (Ray alone waits minutes); generous for a loaded machine
    with pytest.raises(ClusterError, match="expected 'local', 'auto', HOST:PORT"), connect("no-port-here"):
        pass


def test_without_ray_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # how Python marks a module that is not installed
    with pytest.raises(ClusterError, match=EXTRA.replace("[", r"\[").replace(".", r"\.")), connect("local"):
        pass


@pytest.mark.slow  # about 30 s; the two other Ray tests keep a real cluster in the default suite
def test_frontier_cli_on_ray_local_killed_and_rerun_gives_the_same_cells(tiny_no_oracle_run, local_rows, tmp_path):
    """The CLI path end to end, on a cluster it starts itself: the driver SIGKILLed while it writes the 3rd cell,
    then the same command again; the cells equal the local runner's and the folder passes ``check``."""
    cmd = [*console_script(), "frontier", "--log", str(tiny_no_oracle_run), "--budgets", "10", "--policy",
           "random,sparq", "--n-seeds", "2", "--curve-points", "1", "--eval-episodes", "3", "--out", str(tmp_path),
           "--ray", "local", "--replay", "logged"]
    killed = subprocess.run(cmd, capture_output=True, text=True, env={**script_env(), ENV: "cell:3"}, timeout=600)
    assert killed.returncode == -9, killed.stderr[-2000:]
    assert len(list((tmp_path / "cells").iterdir())) >= 2  # what finished before the kill is on disk
    done = subprocess.run(cmd, capture_output=True, text=True, env=script_env(), timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = pq.read_table(tmp_path / "frontier.parquet").to_pylist()
    cell_id = lambda r: CellSpec(r["policy"], r["budget_pct"], r["seed"], "", 1, 3).cell_id  # noqa: E731
    assert _rows({cell_id(r): r for r in rows}) == local_rows
    assert check_paths([tmp_path]).sound


def test_cli_refuses_an_unreachable_cluster_in_one_line(tiny_no_oracle_run, tmp_path):
    done = subprocess.run([*console_script(), "frontier", "--log", str(tiny_no_oracle_run), "--out", str(tmp_path),
                           "--ray", "127.0.0.1:1"], capture_output=True, text=True, env=script_env(), timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "cannot reach a Ray cluster at 127.0.0.1:1" in done.stderr
