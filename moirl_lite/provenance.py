"""Results files that say where they came from: command, config, seed, git commit, wall time, machine, numerics, versions.

Every number the book prints from a long run is read from such a file (Chapter 0 explains the
convention). ``write_results`` writes JSON; ``read_results`` reads it back and checks the
provenance block is there.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

PACKAGES = ("moirl_lite", "torch", "numpy", "gymnasium", "mo-gymnasium", "mujoco", "cvxpy")


def git_commit() -> dict:
    """The commit of the checkout the library runs from, and whether it had uncommitted changes."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, check=False,
                                    capture_output=True, text=True, timeout=10).stdout.strip())
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


def cpu_model() -> str:
    """The processor's name (``/proc/cpuinfo``'s model name on Linux), e.g. ``AMD EPYC``."""
    from .config import cpuinfo

    return cpuinfo("model name") or platform.processor() or platform.machine()


#: MKL's names for the values ``mkl_cbwr_get(MKL_CBWR_BRANCH)`` returns (mkl_cbwr.h).
_MKL_BRANCHES = {0: "OFF", 1: "OFF", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3", 7: "SSE4_1", 8: "SSE4_2",
                 9: "AVX", 10: "AVX2", 12: "AVX512", 14: "AVX512_E1", 15: "AVX512_E2", 16: "AVX512_E3",
                 17: "AVX512_E4", 18: "AVX2_E1", 19: "AVX512_E5"}


def mkl_branch() -> str | None:
    """The code branch MKL inside torch really uses (``OFF``: no reproducibility mode), or None if unknown.

    MKL has no Python binding; torch's CPU library exports MKL's service function, which ctypes can call.
    On a non-Intel processor MKL reports ``AUTO`` for an explicit branch."""
    import ctypes

    import torch

    try:
        lib = ctypes.CDLL(str(Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"))
        get = lib.mkl_serv_cbwr_get
    except (OSError, AttributeError):
        return None
    get.argtypes, get.restype = [ctypes.c_int], ctypes.c_int
    value = get(1)  # MKL_CBWR_BRANCH
    return _MKL_BRANCHES.get(value & 0xFFFF, str(value)) + (",STRICT" if value & 0x10000 else "")


def numerics() -> dict:
    """How this process rounds (Chapter 0): the mode, MKL's branch, torch's vector ISA, the CPU, and a probe
    digest — equal digests mean batch-1 actor arithmetic is bit-identical (:func:`moirl_lite.replay.probe_digest`)."""
    import torch

    from .config import numerics_mode
    from .replay import probe_digest

    return {"mode": numerics_mode(), "mkl_cbwr": os.environ.get("MKL_CBWR"), "mkl_branch": mkl_branch(),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(), "cpu_model": cpu_model(),
            "probe": probe_digest()}


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_model": cpu_model(), "cpu_count": os.cpu_count(), "python": sys.version.split()[0]}


def versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance(config: dict, seed: int | None, wall_time_s: float, command: list[str] | None = None,
               git: dict | None = None) -> dict:
    """The provenance block of a results file; pass ``git`` taken when the run started."""
    return {"command": command if command is not None else sys.argv, "config": config, "seed": seed,
            "git": git if git is not None else git_commit(), "wall_time_s": round(float(wall_time_s), 2), "machine": machine(),
            "numerics": numerics(), "versions": versions(), "written": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def write_results(path, results: dict, provenance_block: dict) -> Path:
    """Write ``results`` plus its ``provenance`` as JSON, atomically (:func:`moirl_lite.files.atomic_path`)."""
    from .files import atomic_path

    path = Path(path)
    text = json.dumps(_plain({"results": results, "provenance": provenance_block}), indent=1)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def read_results(path) -> dict:
    """Read a results file; ``ValueError`` naming the file if it is not one."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: not a readable results file ({err}).") from None
    if not isinstance(data, dict) or "results" not in data or "provenance" not in data:
        raise ValueError(f"{path}: a results file needs 'results' and 'provenance'.")
    return data
