"""The same seed, the same run on any x86-64 machine: the numerics pinned at import, recorded, compared on reuse.

The forced-path test runs the tiny log and the tiny cell of ``tests/fingerprint.py`` in fresh processes under the
code paths MKL and ATen would take on other CPUs (``MKL_ENABLE_INSTRUCTIONS``, ``ATEN_CPU_CAPABILITY``), which must
all give the committed digests, and once under ``MKL_CBWR=AUTO`` (MKL's own choice of path), which must not: the
control that shows the tiny run sees MKL's path at all. On an AMD CPU MKL ignores ``MKL_ENABLE_INSTRUCTIONS`` (the
unpinned run does not move either, measured), so there the control carries the test; on an Intel CPU each forced
set is another path.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from sparq_replay import numerics
from tests.fingerprint import COMMITTED, fingerprint

FINGERPRINT = Path(__file__).parent / "fingerprint.py"


def _fresh(env: dict[str, str]) -> dict:
    """The fingerprint made in a fresh interpreter with ``env`` over this one's (a library reads its code path
    once, at its first use, so each path needs a process of its own)."""
    base = {k: v for k, v in os.environ.items() if k not in numerics.SETTINGS}  # this process's pins are not theirs
    out = subprocess.run([sys.executable, str(FINGERPRINT)], env={**base, **env}, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _committed() -> dict:
    return json.loads(COMMITTED.read_text())


def test_the_committed_fingerprint_is_made_here(short_no_oracle_run):
    """This machine makes the committed tiny log and cell, bit for bit: if not, its numbers are not the docs'
    (the message says what this machine runs and what the fingerprint was made with)."""
    found, committed = fingerprint(short_no_oracle_run), _committed()
    assert (found["log"], found["cell"]) == (committed["log"], committed["cell"]), (
        f"this machine ({found['cpu']}: {found['numerics']}) does not make the committed numbers (made on "
        f"{committed['made_on']}: {committed['numerics']}); after a deliberate change: python tests/fingerprint.py --write")


#: The paths other CPUs take: an older one's (SSE4.2 MKL; with ATen's AVX-512 kernels, the paths of two machines
#: in one process), an AVX2 one's. This process's own run is an AVX-512 CPU's where the machine has it.
FORCED = [{"MKL_ENABLE_INSTRUCTIONS": "SSE4_2", "ATEN_CPU_CAPABILITY": "avx512"}, {"MKL_ENABLE_INSTRUCTIONS": "AVX2"}]


@pytest.mark.skipif("avx2" not in numerics.cpu_flags(), reason="the forced paths are x86-64 AVX2 ones")
def test_forced_code_paths_make_the_same_log_and_cell():
    """Under the pinned default, MKL forced to other instruction sets and ATen to AVX-512 (where the CPU has it)
    make the committed log and cell; MKL left to choose its path (``MKL_CBWR=AUTO``) makes others."""
    committed = _committed()
    for forced in FORCED:
        if forced.get("ATEN_CPU_CAPABILITY") == "avx512" and "avx512f" not in numerics.cpu_flags():
            forced = {k: v for k, v in forced.items() if k != "ATEN_CPU_CAPABILITY"}
        found = _fresh(forced)
        assert found["mkl_branch"] == "COMPATIBLE", forced
        assert (found["log"], found["cell"]) == (committed["log"], committed["cell"]), forced
    control = _fresh({"MKL_CBWR": "AUTO"})  # a variable the caller set is left as set
    assert control["mkl_branch"] != "COMPATIBLE" and "MKL_CBWR" not in control["numerics"]
    assert control["log"] != committed["log"] and control["cell"] != committed["cell"]


def test_torch_computing_before_the_import_is_warned(tmp_path):
    """Torch imported first is fine (MKL starts at its first product); torch computing first is not: the pins come
    too late and the platform record says so, in one warning."""
    code = ("import warnings, torch; torch.ones(8, 8) @ torch.ones(8, 8)\n"
            "import sparq_replay\nfrom sparq_replay import numerics\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always'); p = numerics.platform(1)\n"
            "print(p['mkl_branch'], '|', '; '.join(str(x.message) for x in w))\n")
    base = {k: v for k, v in os.environ.items() if k not in numerics.SETTINGS}
    out = subprocess.run([sys.executable, "-c", code], env=base, capture_output=True, text=True, timeout=120,
                         check=True).stdout
    branch, said = out.split("|", 1)
    assert branch.strip() != "COMPATIBLE" and "torch computed before sparq_replay was imported" in said


def test_the_platform_is_in_every_manifest(short_run):
    from sparq_replay.log.manifest import Manifest

    recorded = Manifest.load(short_run).platform
    assert {"cpu", "instructions", "mkl", "mkl_branch", "aten_capability", "threads", "settings", "versions"} <= set(
        recorded)
    assert recorded["mkl_branch"] == "COMPATIBLE" and recorded["threads"] == 1
    assert set(numerics.DECIDING) <= set(recorded["versions"])
    assert not numerics.numerics_differences(recorded, numerics.here())


def _elsewhere(run: Path, to: Path, status: str | None = None, platform: dict | None = None) -> Path:
    """A copy of ``run`` whose manifest says it was made with MKL's own path on another CPU (or ``platform``)."""
    from sparq_replay.log.manifest import Manifest

    shutil.copytree(run, to)
    m = Manifest.load(to)
    m.platform = platform if platform is not None else {**m.platform, "mkl_branch": "AUTO", "cpu": "Intel Xeon"}
    if status:
        m.status = status
    m.save(to)
    return to


@pytest.mark.parametrize("status", ["complete", "interrupted"])
def test_a_run_of_other_numerics_is_not_resumed_nor_taken(short_run, tmp_path, status):
    """``--resume`` of a run made with other numerics (or before they were recorded) is refused, naming what
    differs, and its files are left as they were; an online comparison does not take it as its run."""
    from sparq_replay.online.collect import CollectOptions, RunExistsError, collect_run
    from sparq_replay.online.runs import OnlineRun, finished
    from tests.conftest import short_config

    for name, platform in (("auto", None), ("old", {})):
        run = _elsewhere(short_run, tmp_path / name / short_run.name, status, platform)
        before = sorted((p.name, p.stat().st_size) for p in run.rglob("*"))
        with pytest.raises(RunExistsError, match="other numerics") as err:
            collect_run(run.parent, short_config(), "random", 0, CollectOptions(resume=True))
        assert ("mkl_branch AUTO, not COMPATIBLE" in str(err.value)) if platform is None else ("unrecorded" in str(err.value))
        assert sorted((p.name, p.stat().st_size) for p in run.rglob("*")) == before
        assert not finished(OnlineRun("log", "random", 30.0, 0, run.parent, short_config()))


def test_reuse_leaves_runs_of_other_numerics_with_a_warning(short_run, tmp_path):
    from sparq_replay.numerics import NumericsWarning
    from sparq_replay.online.runs import OnlineRun, link_finished_runs
    from tests.conftest import short_config

    _elsewhere(short_run, tmp_path / "source" / "online" / short_run.name)
    run = OnlineRun("log", "random", 30.0, 0, tmp_path / "study" / "online", short_config())
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        assert link_finished_runs([run], tmp_path / "study", [tmp_path / "source"]) == 0
    assert not run.run_dir.exists()
    assert [w.category for w in said] == [NumericsWarning] and "mkl_branch AUTO, not COMPATIBLE" in str(said[0].message)


def test_check_notes_runs_and_frontiers_of_other_numerics(short_run, tmp_path):
    from sparq_replay.log.check import check_paths

    _elsewhere(short_run, tmp_path / "runs" / short_run.name)
    frontier = tmp_path / "results" / "frontier-x"
    frontier.mkdir(parents=True)
    (frontier / "frontier.json").write_text(json.dumps({"log": "x"}))  # a folder of before: numerics unrecorded
    report = check_paths([tmp_path / "runs", tmp_path / "results"])
    assert len(report.other_numerics) == 2 and "mkl_branch AUTO, not COMPATIBLE" in report.other_numerics[0]
    assert "unrecorded" in report.other_numerics[1] and "2 made with other numerics" in report.summary()
    assert report.sound  # sound files: a note, not a problem


def test_a_frontier_folder_of_other_numerics_is_refused(tiny_no_oracle_run, tmp_path):
    from sparq_replay.log import lock
    from sparq_replay.replay.frontier import FrontierError, FrontierPlan, FrontierStore
    from sparq_replay.replay.stream import load_replay_log

    log = load_replay_log(tiny_no_oracle_run)
    plan = FrontierPlan(str(tiny_no_oracle_run), (20.0,), ("random",), (0,), curve_points=1, eval_episodes=2)
    store = FrontierStore(tmp_path / "f", plan, log)
    record = json.loads((tmp_path / "f" / "frontier.json").read_text())
    assert record["numerics"] == numerics.numerics_label(numerics.here())
    lock.release(lock.folder_lock(store.folder))  # the store's writer gone, as when its command ended
    (tmp_path / "f" / "frontier.json").write_text(json.dumps({**record, "numerics": "x86_64, MKL AUTO, Intel Xeon"}))
    with pytest.raises(FrontierError, match="numerics"):
        FrontierStore(tmp_path / "f", plan, log)
