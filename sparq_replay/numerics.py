"""What decides a run's floating-point numbers beside its seed: pinned where a setting makes them travel, recorded.

The same seed gave another run on another x86 machine: torch's matrix products go through Intel MKL, whose code
path (and so the order of its sums) depends on the CPU it finds, and one product in the last bit apart is another
trajectory a few hundred steps later. MKL's conditional numerical reproducibility fixes that: with
``MKL_CBWR=COMPATIBLE`` MKL takes the one code path every x86-64 processor has, whatever else the CPU offers.
:func:`pin` sets it (and ATen's vector width, ``ATEN_CPU_CAPABILITY=avx2``, on a CPU that has AVX2) when the
package is imported, before torch can have started MKL: the console script and every worker import this package
first, and a forked or spawned worker inherits the environment. A variable the caller set is left as set;
``SPARQ_REPLAY_NUMERICS=native`` leaves both to the libraries (faster, this machine's numbers only).

What was measured here (docs/reproducibility.md): on an AMD EPYC with AVX-512, MKL 2024.2, ``MKL_CBWR`` unset,
``AUTO`` and ``COMPATIBLE`` give three different runs of one seed; under ``COMPATIBLE`` the run and a replay cell are
the same bit for bit whatever ``MKL_ENABLE_INSTRUCTIONS`` (SSE4_2, AVX2, AVX512) or ``ATEN_CPU_CAPABILITY`` (avx2,
avx512) say, and only ATen's scalar kernels (``default``: a CPU without AVX2) make another run.

:func:`platform` reads what is in force in this process (MKL's branch is asked of MKL itself, not of the
environment, so a caller that ran torch before importing the package is seen as such), and :func:`numerics_key`
keeps of it what decides the numbers: a manifest records the first, reuse compares the second
(:func:`numerics_differences`).
"""

from __future__ import annotations

import ctypes
import os
import platform as _platform
import warnings
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from sparq_replay.rows import JsonObject

#: The opt-out: ``native`` leaves MKL and ATen to choose their code paths (this machine's numbers only).
OPT_OUT = "SPARQ_REPLAY_NUMERICS"
#: MKL's one code path on every x86-64 processor (its conditional numerical reproducibility).
MKL_MODE = "COMPATIBLE"
#: ATen's vector kernels: the same bits under AVX2 and AVX-512 (measured), so every AVX2 machine takes AVX2.
ATEN_MODE = "avx2"
#: The variables that choose a library's code path or thread count, recorded as the process saw them.
SETTINGS = ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "MKL_ENABLE_INSTRUCTIONS", "ONEDNN_MAX_CPU_ISA", "MKL_NUM_THREADS",
            "OMP_NUM_THREADS", OPT_OUT)
#: The packages whose versions decide the numbers (the rest of a manifest's versions are recorded, not compared).
DECIDING = ("torch", "stable-baselines3", "pybullet", "numpy")
#: MKL's branch codes (mkl_service.h: ``MKL_CBWR_*``).
MKL_BRANCHES = {0: "OFF", 1: "BRANCH_OFF", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3", 7: "SSE4_1",
                8: "SSE4_2", 9: "AVX", 10: "AVX2", 11: "AVX512_MIC", 12: "AVX512", 13: "AVX512_MIC_E1",
                14: "AVX512_E1"}
#: What a record written before platforms were recorded holds.
UNRECORDED = "unrecorded (made before sparq-replay 0.2.0 recorded its numerics)"


class NumericsWarning(UserWarning):
    """This process's numbers do not follow the pinned code paths (torch ran before the package was imported)."""


def cpu_flags() -> set[str]:
    """The CPU's instruction-set flags (Linux's /proc/cpuinfo; empty where it cannot be read)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.partition(":")[2].split())
    except OSError:
        pass
    return set()


def cpu_model() -> str:
    """The CPU's model name, or the platform's own word for it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return _platform.processor() or _platform.machine()


def pin() -> None:
    """Pin MKL's and ATen's code paths for this process and its workers, unless the caller chose (a variable
    set, or ``SPARQ_REPLAY_NUMERICS=native``). Cheap: no library is imported. Called when the package is imported."""
    if os.environ.get(OPT_OUT, "").lower() == "native":
        return
    os.environ.setdefault("MKL_CBWR", MKL_MODE)
    if "avx2" in cpu_flags():  # on a CPU without AVX2, asking ATen for it would crash with an illegal instruction
        os.environ.setdefault("ATEN_CPU_CAPABILITY", ATEN_MODE)


def _mkl_branch() -> str:
    """The branch MKL runs in this process, asked of MKL (which fixes it at its first call); 'none' without MKL."""
    import torch

    if not torch.backends.mkl.is_available():
        return "none"
    lib_dir = Path(torch.__file__).parent / "lib"
    for name in ("libtorch_cpu.so", "libtorch_cpu.dylib", "torch_cpu.dll"):
        if (lib_dir / name).exists():
            try:
                get = ctypes.CDLL(str(lib_dir / name)).mkl_serv_cbwr_get
            except (OSError, AttributeError):
                break
            get.restype, get.argtypes = ctypes.c_int, [ctypes.c_int]
            code = get(1)  # MKL_CBWR_BRANCH
            return MKL_BRANCHES.get(code, f"code {code}")
    return "unknown"


@cache
def _mkl_version() -> str:
    import torch

    if not torch.backends.mkl.is_available():
        return "none"
    for line in torch.__config__.show().splitlines():
        if "Math Kernel Library Version" in line:
            return line.split("Version", 1)[1].split("-")[0].strip()
    return "unknown"


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def platform(threads: int) -> JsonObject:
    """What decides this process's numbers, as in force now, for work run with ``threads`` torch threads: the CPU,
    its instruction sets, MKL's version and branch, ATen's vector width, the variables that choose them, the thread
    count and the deciding packages' versions. Imports torch. Warns (:class:`NumericsWarning`) when the pins asked
    for are not in force."""
    import torch

    flags = cpu_flags()
    record = {
        "cpu": cpu_model(), "machine": _platform.machine(), "os": f"{_platform.system()} {_platform.release()}",
        "instructions": [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "amx_tile") if f in flags],
        "mkl": _mkl_version(), "mkl_branch": _mkl_branch(), "aten_capability": torch.backends.cpu.get_cpu_capability(),
        "threads": int(threads), "settings": {k: os.environ[k] for k in SETTINGS if k in os.environ},
        "python": _platform.python_version(), "versions": {name: _version(name) for name in DECIDING},
    }
    problem = pin_problem(record)
    if problem:
        warnings.warn(problem, NumericsWarning, stacklevel=2)
    return record


def pin_problem(record: dict[str, Any]) -> str | None:
    """Why a platform record's code paths are not the ones its settings asked for, or None."""
    settings = record.get("settings", {})
    asked = settings.get("MKL_CBWR", "").split(",")[0].upper()
    wrong = []
    if asked and record["mkl_branch"] not in ("none", "unknown", asked) and asked in MKL_BRANCHES.values():
        wrong.append(f"MKL runs its {record['mkl_branch']} code path, not the MKL_CBWR={asked} asked")
    aten = settings.get("ATEN_CPU_CAPABILITY", "").upper()
    if aten in ("AVX2", "AVX512", "DEFAULT") and record["aten_capability"] != aten:
        wrong.append(f"ATen runs {record['aten_capability']}, not the ATEN_CPU_CAPABILITY={aten.lower()} asked")
    if not wrong:
        return None
    return (f"{'; '.join(wrong)}: torch computed before sparq_replay was imported, so this process's numbers are "
            "this machine's only (import sparq_replay before any torch computation, or set the variables before "
            "Python starts)")


def numerics_key(record: dict[str, Any] | None) -> JsonObject:
    """What of a platform record decides the numbers: MKL's branch and ATen's vector width and the deciding
    versions; the CPU too where MKL's branch is not the one every x86-64 CPU takes. The thread count is recorded,
    not compared: one and two torch threads gave the same bits (a tiny run and four batched cells, measured)."""
    if not record:
        return {"numerics": UNRECORDED}
    key: dict[str, Any] = {"machine": record["machine"], "mkl_branch": record["mkl_branch"],
                           "aten_capability": record["aten_capability"],
                           **{f"version {k}": v for k, v in record["versions"].items()}}
    if record["mkl_branch"] != MKL_MODE:
        key["cpu"] = record["cpu"]
    return key


def numerics_differences(recorded: dict[str, Any] | None, current: dict[str, Any]) -> list[str]:
    """Each numerics setting two platform records disagree on, as 'name: recorded, not current' (empty: the same
    numbers)."""
    old, new = numerics_key(recorded), numerics_key(current)
    if "numerics" in old or "numerics" in new:
        return [] if old == new else [f"numerics {numerics_label(recorded)}, not {numerics_label(current)}"]
    return [f"{k} {old.get(k, 'unrecorded')}, not {new.get(k, 'unrecorded')}" for k in sorted(old.keys() | new.keys())
            if old.get(k) != new.get(k)]


def numerics_label(record: dict[str, Any] | None) -> str:
    """A platform record's numerics in a few words (for ``check`` and the frontier's record)."""
    key = numerics_key(record)
    if "numerics" in key:
        return str(key["numerics"])
    versions = ", ".join(f"{k.split(' ', 1)[1]} {v}" for k, v in key.items() if k.startswith("version "))
    cpu = f", {key['cpu']}" if "cpu" in key else ""
    return f"{key['machine']}, MKL {key['mkl_branch']}, ATen {key['aten_capability']}{cpu}; {versions}"



@cache
def here(threads: int = 1) -> JsonObject:
    """This process's :func:`platform` for work with ``threads`` torch threads, read once (MKL's branch and ATen's
    width are fixed at their first use, so they cannot change after)."""
    return platform(threads)
