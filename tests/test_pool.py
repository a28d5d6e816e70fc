"""The local pool's forked workers: they end with their driver, however it ends, and make the driver's cells."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DRIVER = '''
import os
import time

from sparq_replay.cluster.pool import LocalPool


def pids_after(seconds):
    time.sleep(seconds)
    return os.getpid(), os.getppid()


if __name__ == "__main__":
    pids = set()
    pool = LocalPool(2)  # held: a pool no longer referenced ends its workers itself
    pool.map(pids_after, [(0.5,), (0.5,)], lambda i, both: pids.update(both))
    print(" ".join(map(str, sorted(pids))), flush=True)  # the two workers and the fork server they came from
    time.sleep(600)
'''


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"  # a zombie has ended; only its parent's reaping is left


def test_the_workers_end_when_their_driver_is_killed(tmp_path):
    """The driver SIGKILLed (no cleanup at all, as the tune kill test's fail point does): both workers and their fork
    server are gone within seconds, instead of waiting on forever (seen: 13 minutes, 600 MB each)."""
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    driver = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        workers = [int(p) for p in driver.stdout.readline().split()]
        assert len(workers) == 3 and driver.pid not in workers and all(_alive(p) for p in workers), workers
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
        deadline = time.time() + 20
        while time.time() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers), "a worker or the fork server outlived its driver"
    finally:
        driver.kill()


def test_cells_in_forked_workers_equal_the_cells_made_in_this_process(tiny_no_oracle_run):
    """A worker forked from the preloaded server starts with the server's imported state (torch's, NumPy's); every
    random choice of a cell is seeded, so two walks in forked workers give this process's cells bit for bit."""
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.runner import LocalRunner

    log = str(tiny_no_oracle_run.resolve())
    specs = [CellSpec("sparq", 10.0, s, log, curve_points=1, eval_episodes=2) for s in (0, 1)]

    def rows(runner: LocalRunner) -> dict[str, dict]:
        found: dict[str, dict] = {}
        runner.run(specs, lambda spec, result: found.__setitem__(
            spec.cell_id, {k: v for k, v in result.row.items() if k != "wall_time"}))
        return found

    forked = rows(LocalRunner(2))  # two walks of one cell, one a worker
    assert len(forked) == 2 and forked == rows(LocalRunner(1))  # one walk of both, here
