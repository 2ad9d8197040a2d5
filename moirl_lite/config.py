"""One switch for budgets, and seeding.

Every notebook and the command line ask :func:`fast_mode` whether to shrink their budgets,
so CI can execute the whole book in minutes while readers run the full experiments.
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


def project_root():
    """The repository root, where ``data/`` and ``results/`` live (``MOIRL_ROOT`` overrides)."""
    from pathlib import Path

    root = os.environ.get("MOIRL_ROOT")
    return Path(root) if root else Path(__file__).resolve().parent.parent
