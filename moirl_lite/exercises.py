"""Checks for the book's exercises: compare a student's function with the library's on random inputs.

The convention (Chapter 0): each exercise is three notebook cells, tagged ``exercise-stub`` (a
function that raises ``NotImplementedError``), ``exercise-solution`` (a reference, folded away in
the rendered book) and ``exercise-check`` (one call to a ``check_*`` function below); all three also
carry the tag ``exercise:<name>``. Each check raises ``AssertionError`` naming the first input on
which the answer is wrong, and returns the number of inputs it passed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .metrics import hypervolume, optimality_interval, pareto_filter


def _report(name: str, n: int) -> int:
    print(f"✓ {name}: your answer matches the reference on {n} random inputs.")
    return n


def random_front_2d(rng: np.random.Generator, n: int | None = None, concave: bool | None = None) -> np.ndarray:
    """A random two-objective Pareto front: n points with increasing first and decreasing second objective."""
    n = int(rng.integers(1, 9)) if n is None else n
    concave = bool(rng.integers(2)) if concave is None else concave
    x = np.sort(rng.uniform(0.0, 10.0, size=n))
    t = np.sort(rng.uniform(0.05, 1.0, size=n))
    y = -10.0 * (t**2 if concave else np.sqrt(t))
    return pareto_filter(np.stack([x, y], axis=1))


def check_optimality_interval(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 1.1: ``fn(front, i)`` returns (lo, hi) of ω₁ where point i is optimal, or None."""
    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        front = random_front_2d(rng)
        i = int(rng.integers(len(front)))
        expected = optimality_interval(front, i)
        got = fn(front.copy(), i)
        if expected is None:
            assert got is None, f"Trial {trial}: point {i} of\n{front}\nis never optimal, but you returned {got}."
        else:
            assert got is not None, f"Trial {trial}: point {i} of\n{front}\nis optimal on {expected}; you returned None."
            assert np.allclose(got, expected, atol=1e-7), (
                f"Trial {trial}: point {i} of\n{front}\nis optimal on {expected}; you returned {got}."
            )
    return _report("optimality interval", n_trials)


def check_hypervolume_2d(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 1.2: ``fn(points, ref)`` returns the 2-D hypervolume (maximization) above ``ref``."""
    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        points = rng.uniform(-5.0, 10.0, size=(int(rng.integers(1, 12)), 2))
        if trial % 3 == 0:  # include exact fronts, duplicates and points that do not beat ref
            points = np.concatenate([random_front_2d(rng), points[:2], points[:1]])
        ref = rng.uniform(-12.0, 0.0, size=2)
        expected = hypervolume(points, ref)
        got = float(fn(points.copy(), ref.copy()))
        assert np.isclose(got, expected, rtol=1e-9, atol=1e-9), (
            f"Trial {trial}: hypervolume of\n{points}\nabove {ref} is {expected:.6f}; you returned {got:.6f}."
        )
    return _report("2-D hypervolume", n_trials)
