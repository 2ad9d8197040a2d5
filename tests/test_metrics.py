import numpy as np
import pytest
from pymoo.indicators.hv import HV

from moirl_lite.exercises import random_front_2d
from moirl_lite.metrics import (
    convex_coverage_set,
    dominates,
    expected_utility,
    hypervolume,
    normalized_return,
    optimality_interval,
    pareto_filter,
)
from moirl_lite.preferences import simplex_grid


def pymoo_hv(points, ref):
    # pymoo minimizes: negate both the points and the reference point
    return float(HV(ref_point=-np.asarray(ref, dtype=float))(-np.asarray(points, dtype=float)))


def test_pareto_filter_known_answer():
    P = [[1, 5], [2, 4], [2, 4], [1, 4], [0, 6], [3, 1], [2, 2]]
    np.testing.assert_array_equal(pareto_filter(P), [[1, 5], [2, 4], [0, 6], [3, 1]])
    assert dominates([2, 4], [1, 4]) and not dominates([2, 4], [2, 4])


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("seed", range(10))
def test_hypervolume_matches_pymoo(d, seed):
    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 1, size=(int(rng.integers(1, 25)), d))
    ref = np.full(d, -0.1)
    assert np.isclose(hypervolume(points, ref), pymoo_hv(points, ref), rtol=1e-10)


@pytest.mark.parametrize("d", [2, 3])
def test_hypervolume_matches_a_brute_force_grid(d):
    rng = np.random.default_rng(42)
    points = rng.integers(1, 8, size=(6, d))  # integer corners: a unit grid counts the volume exactly
    cells = np.stack(np.meshgrid(*[np.arange(8) + 0.5] * d, indexing="ij"), axis=-1).reshape(-1, d)
    covered = np.any(np.all(cells[:, None, :] <= points[None, :, :], axis=2), axis=1)
    assert hypervolume(points, np.zeros(d)) == pytest.approx(covered.sum())


def test_hypervolume_ignores_points_that_do_not_beat_ref_and_checks_dimensions():
    assert hypervolume([[1.0, 1.0], [5.0, -1.0]], [0.0, 0.0]) == pytest.approx(1.0)
    assert hypervolume([[-1.0, 2.0]], [0.0, 0.0]) == 0.0
    with pytest.raises(ValueError, match="objectives"):
        hypervolume([[1.0, 1.0]], [0.0, 0.0, 0.0])


def test_convex_coverage_set_agrees_with_a_dense_weight_sweep():
    rng = np.random.default_rng(0)
    for _ in range(20):
        front = random_front_2d(rng, n=8)
        W = simplex_grid(2, 4000)
        winners = {int(i) for i in np.argmax(W @ front.T, axis=1)}
        ccs = convex_coverage_set(front)
        assert {tuple(p) for p in ccs} == {tuple(front[i]) for i in winners}


def test_optimality_interval_agrees_with_a_dense_weight_sweep():
    rng = np.random.default_rng(1)
    w = np.linspace(0, 1, 20001)
    for _ in range(30):
        front = random_front_2d(rng)
        values = np.outer(w, front[:, 0]) + np.outer(1 - w, front[:, 1])
        for i in range(len(front)):
            wins = w[values[:, i] >= values.max(axis=1) - 1e-12]
            interval = optimality_interval(front, i)
            if len(wins) == 0:
                assert interval is None or interval[1] - interval[0] < 1e-4
            else:
                assert interval is not None
                assert abs(interval[0] - wins.min()) < 1e-4 and abs(interval[1] - wins.max()) < 1e-4


def test_expected_utility_known_answer():
    front = [[1.0, 0.0], [0.0, 1.0]]
    weights = [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    assert expected_utility(front, weights) == pytest.approx((1 + 0.5 + 1) / 3)
    with pytest.raises(ValueError):
        expected_utility(front, [[0.7, 0.7]])


def test_normalized_return():
    assert normalized_return(5.0, 1.0, 9.0) == pytest.approx(0.5)
    np.testing.assert_allclose(normalized_return([1.0, 9.0], [1.0, 1.0], [9.0, 9.0]), [0.0, 1.0])
    with pytest.raises(ValueError, match="coincide"):
        normalized_return(1.0, 2.0, 2.0)


def test_iqm_known_answers_and_rliable():
    from rliable import metrics as rly

    from moirl_lite.metrics import iqm, iqm_interval

    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([[0.0, 100.0], [1.0, 2.0]]) == pytest.approx(1.5)  # the outliers 0 and 100 are cut
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(size=(int(rng.integers(2, 7)), int(rng.integers(1, 5))))
        assert iqm(x) == pytest.approx(float(rly.aggregate_iqm(x)))
    x = rng.uniform(size=(5, 3))
    lo, hi = iqm_interval(x, reps=500)
    assert lo <= iqm(x) <= hi and hi - lo > 0
    with pytest.raises(ValueError, match="at least 2 runs"):
        iqm_interval(x[:1])  # one run: no spread to resample
    with pytest.raises(ValueError):
        iqm([])
