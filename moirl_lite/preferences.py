"""Preferences ω on the probability simplex (paper §2, Eq. 1) and the weight sets used to sweep them.

Taught in Chapter 1 ("Multi-objective MDPs").
"""

from __future__ import annotations

import numpy as np

SIMPLEX_TOL = 1e-8


def validate_preference(omega, dim: int | None = None, tol: float = SIMPLEX_TOL) -> np.ndarray:
    """Return ω as a float array after checking that it lies on the unit simplex (paper §2).

    Raises ``ValueError`` naming the problem when ω is not one-dimensional, has the wrong length,
    holds a non-finite or negative entry, or does not sum to one.
    """
    w = np.asarray(omega, dtype=float)
    if w.ndim != 1:
        raise ValueError(f"A preference must be a 1-D vector, got shape {w.shape}.")
    if dim is not None and w.shape[0] != dim:
        raise ValueError(f"Preference has {w.shape[0]} entries but there are {dim} objectives.")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"Preference {w.tolist()} has a non-finite entry.")
    if np.any(w < -tol):
        raise ValueError(f"Preference {w.tolist()} has a negative entry; preferences lie on the simplex.")
    if abs(w.sum() - 1.0) > max(tol, 1e-6 * w.size):
        raise ValueError(f"Preference {w.tolist()} sums to {w.sum():.6g}, not 1; preferences lie on the simplex.")
    return w


def validate_preferences(omegas, dim: int | None = None) -> np.ndarray:
    """Validate a stack of preferences shaped ``(n, d)``; returns it as a float array."""
    W = np.asarray(omegas, dtype=float)
    if W.ndim != 2:
        raise ValueError(f"Expected preferences shaped (n, d), got shape {W.shape}.")
    for w in W:
        validate_preference(w, dim if dim is not None else W.shape[1])
    return W


def simplex_grid(dim: int, divisions: int) -> np.ndarray:
    """All points of the simplex whose coordinates are multiples of ``1/divisions``, shaped ``(n, dim)``.

    ``simplex_grid(2, 20)`` is ``[0, 1], [0.05, 0.95], ..., [1, 0]`` (the paper's Figure 3 resolution).
    """
    if dim < 1 or divisions < 1:
        raise ValueError("dim and divisions must be positive.")
    points = np.array(list(_compositions(divisions, dim)), dtype=float) / divisions
    return points[np.lexsort(points.T[::-1])[::-1]]


def _compositions(total: int, parts: int):
    """All tuples of ``parts`` non-negative integers summing to ``total``."""
    if parts == 1:
        yield (total,)
        return
    for first in range(total + 1):
        for rest in _compositions(total - first, parts - 1):
            yield (first, *rest)


def transfer_sweep(step: float = 0.05, interior_only: bool = True) -> np.ndarray:
    """The paper's two-objective sweep ω_i = [1 − step·i, step·i] (Figure 3, Tables 3/6).

    With ``interior_only`` (the default) i = 1..19 for ``step=0.05``; otherwise i = 0..20.
    """
    n = round(1.0 / step)
    if not np.isclose(n * step, 1.0):
        raise ValueError(f"step={step} does not divide 1.")
    idx = np.arange(1, n) if interior_only else np.arange(0, n + 1)
    return np.stack([1.0 - step * idx, step * idx], axis=1)


def projection_sweep() -> np.ndarray:
    """The paper's three-objective sweep of Figure 10 (Mo-Hopper): three edges of the simplex, each
    moving 0.1-steps of weight from one objective to another while the third stays at 0.1.

    ``[0.8 − 0.1i, 0.1 + 0.1i, 0.1]``, ``[0.1, 0.8 − 0.1i, 0.1 + 0.1i]`` and
    ``[0.8 − 0.1i, 0.1, 0.1 + 0.1i]`` for i = 1..7: 21 preferences, shaped ``(21, 3)``.
    """
    i = np.arange(1, 8)[:, None] * 0.1
    hi, lo, rest = 0.8 - i, 0.1 + i, np.full_like(i, 0.1)
    return np.round(np.concatenate([np.hstack([hi, lo, rest]), np.hstack([rest, hi, lo]),
                                    np.hstack([hi, rest, lo])]), 10)


def sweep_edges(prefs) -> list[tuple[np.ndarray, tuple[int, int]]]:
    """Split a projection sweep into its edges: for each run of consecutive preferences in which the same two
    objectives change (and every other one stays fixed), the row indices and those two objectives.

    For :func:`projection_sweep` this gives Figure 10's three panels: objectives (0, 1), (1, 2) and (0, 2).
    Taught in Chapter 6.
    """
    W = validate_preferences(prefs)
    edges, start = [], 0
    while start < len(W):
        if start + 1 == len(W):
            raise ValueError(f"Row {start} of the sweep is an edge of one preference.")
        fixed = np.isclose(W[start + 1], W[start])  # the objectives this edge leaves alone
        moving = np.flatnonzero(~fixed)
        if len(moving) != 2:
            raise ValueError(f"Rows {start} and {start + 1} of the sweep do not move weight between exactly two objectives.")
        end = start + 2
        while end < len(W) and np.array_equal(np.isclose(W[end], W[start]), fixed):
            end += 1
        edges.append((np.arange(start, end), (int(moving[0]), int(moving[1]))))
        start = end
    return edges


def sweep_for(dim: int) -> np.ndarray:
    """The transfer sweep the paper uses for ``dim`` objectives: :func:`transfer_sweep` for two,
    :func:`projection_sweep` for three (Tables 3 and 6)."""
    if dim == 2:
        return transfer_sweep()
    if dim == 3:
        return projection_sweep()
    raise ValueError(f"The paper defines no transfer sweep for {dim} objectives.")
