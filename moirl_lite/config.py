"""One switch for budgets, one for the arithmetic, and seeding.

Every notebook and the command line ask :func:`fast_mode` whether to shrink their budgets,
so CI can execute the whole book in minutes while readers run the full experiments.
:func:`apply_numerics_mode` (run when ``moirl_lite`` is imported) pins torch's CPU arithmetic to one code
path, so that a MuJoCo replay of a shipped network gives the same numbers on Intel and AMD processors.
Taught in Chapter 0 ("How to use this book").
"""

from __future__ import annotations

import os
import random
import sys
from typing import TypeVar

import numpy as np

T = TypeVar("T")

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off", ""}


def fast_mode() -> bool:
    """True when budgets should shrink.

    ``MOIRL_FAST`` decides when it is set (``1/true/yes/on`` or ``0/false/no/off``);
    otherwise fast mode is on exactly when ``CI`` is set, as it is on every CI service.
    """
    value = os.environ.get("MOIRL_FAST")
    if value is None:
        return bool(os.environ.get("CI"))
    value = value.strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise ValueError(f"MOIRL_FAST={value!r} is not understood; use 1 or 0.")


def budget(full: T, fast: T) -> T:
    """``fast`` in fast mode, ``full`` otherwise: ``n_seeds = budget(full=5, fast=2)``."""
    return fast if fast_mode() else full


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python's and NumPy's global generators (and torch's, if imported) and return a Generator."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch = sys.modules.get("torch")  # seed torch only if someone already imported it
    if torch is not None:
        torch.manual_seed(seed)
    return np.random.default_rng(seed)


NUMERICS_MODES = ("portable", "native")


def cpuinfo(field: str) -> str | None:
    """The first ``field`` line of ``/proc/cpuinfo`` (Linux), e.g. ``model name`` or ``flags``; None elsewhere."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(field):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _cpu_flags() -> set[str]:
    return set((cpuinfo("flags") or "").split())


def numerics_mode() -> str:
    """``MOIRL_NUMERICS``: ``portable`` (the default) or ``native``; anything else is an error."""
    mode = os.environ.get("MOIRL_NUMERICS", "portable").strip().lower() or "portable"
    if mode not in NUMERICS_MODES:
        raise ValueError(f"MOIRL_NUMERICS={mode!r} is not understood; use portable or native.")
    return mode


def apply_numerics_mode() -> str:
    """Choose how torch rounds on this CPU, before torch's first matrix product (Chapter 0).

    ``portable`` sets MKL's conditional numerical reproducibility to its AVX2 branch (``MKL_CBWR=AVX2``;
    ``COMPATIBLE`` on a CPU without AVX2) and, on a CPU with AVX-512, torch's own vector kernels to AVX2
    (``ATEN_CPU_CAPABILITY=avx2``). Without it, MKL picks kernels by processor, and a 7th-digit difference in
    one action becomes a fall a few hundred MuJoCo steps later. ``native`` leaves both to the libraries
    (fastest, not reproducible across processors). A value the user already set is never overridden, and a
    setting made after torch's first MKL call has no effect: :func:`moirl_lite.provenance.numerics` reports
    the branch MKL really uses. Returns the mode.
    """
    mode = numerics_mode()
    if mode == "portable":
        flags = _cpu_flags()
        os.environ.setdefault("MKL_CBWR", "AVX2" if "avx2" in flags or not flags else "COMPATIBLE")
        if "avx512f" in flags:
            os.environ.setdefault("ATEN_CPU_CAPABILITY", "avx2")
    return mode


M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def tune_allocator() -> bool:
    """Keep freed memory for reuse in this process instead of handing it back to the OS (glibc only).

    By default glibc serves every block over 128 KiB with a fresh ``mmap`` and returns it on ``free``, so each
    256×256 activation of an update is new memory that page-faults on first touch: about 200 faults per SAC
    update, 7 to 10 % of its time (``benchmarks/bench_throughput.py``, Chapter 0). Raising the mmap and trim
    thresholds lets the heap serve and keep those blocks, as jemalloc or tcmalloc would. Called by the command
    line and the benchmarks, processes that only train; a notebook's kernel is left alone. Returns whether the
    allocator took the settings (False where the C library is not glibc).
    """
    import ctypes
    import platform

    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    # 32 MiB is glibc's largest mmap threshold on 64-bit machines; larger blocks (replay buffers) still use mmap.
    return bool(mallopt(M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 1 << 30))


def project_root():
    """The repository root, where ``data/`` and ``results/`` live (``MOIRL_ROOT`` overrides)."""
    from pathlib import Path

    root = os.environ.get("MOIRL_ROOT")
    return Path(root) if root else Path(__file__).resolve().parent.parent
