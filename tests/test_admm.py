"""Consensus ADMM (Eq. 5): cvxpy and the closed form agree; ADMM finds the centralized optimum."""

import numpy as np
import pytest

from moirl_lite.tabular.admm import (
    RewardSubproblem,
    consensus_admm,
    consensus_coefficients,
    reward_update_closed_form,
)


@pytest.mark.parametrize("solver", ["CLARABEL", "OSQP"])
@pytest.mark.parametrize("lam", [0.0, 0.5])
def test_cvxpy_subproblem_matches_the_closed_form(solver, lam):
    rng = np.random.default_rng(0)
    shape = (6, 4, 2)
    sub = RewardSubproblem(shape, penalty=2.0, lam=lam, low=-1.0, high=1.0, solver=solver)
    for _ in range(10):  # one problem, re-solved with new parameters
        c, v = rng.normal(size=shape), rng.normal(size=shape)
        expected = reward_update_closed_form(c, v, penalty=2.0, lam=lam, low=-1.0, high=1.0)
        np.testing.assert_allclose(sub.solve(c, v), expected, atol=1e-5)


@pytest.mark.parametrize("method", ["closed_form", "cvxpy"])
def test_admm_reaches_the_centralized_optimum(method):
    rng = np.random.default_rng(1)
    n, shape, lam = 3, (5, 4, 2), 0.3
    C = rng.normal(size=(n, *shape))
    # max Σ_i <c_i, r> - (λ/2)||r||² over the box, solved jointly: clip(Σ c_i / (n λ))
    centralized = np.clip(C.sum(axis=0) / (n * lam), -1.0, 1.0)
    res = consensus_admm(C, penalty=1.0, lam=lam, method=method, max_iter=2000, eps_abs=1e-8, eps_rel=1e-7)
    assert res.converged
    np.testing.assert_allclose(res.r_bar, centralized, atol=1e-4)
    np.testing.assert_allclose(res.rewards, np.broadcast_to(centralized, res.rewards.shape), atol=1e-4)
    assert res.primal_residuals[-1] < res.primal_residuals[0]


def test_coefficients_are_preference_weighted_occupancy_gaps():
    rng = np.random.default_rng(2)
    rho_e, rho_a = rng.dirichlet(np.ones(12)).reshape(4, 3), rng.dirichlet(np.ones(12)).reshape(4, 3)
    c = consensus_coefficients([0.25, 0.75], rho_e, rho_a)
    assert c.shape == (4, 3, 2)
    r = rng.normal(size=(4, 3, 2))
    lhs = np.sum(c * r)
    rhs = np.array([0.25, 0.75]) @ (np.einsum("sa,sad->d", rho_e, r) - np.einsum("sa,sad->d", rho_a, r))
    assert np.isclose(lhs, rhs)
    with pytest.raises(ValueError, match="simplex"):
        consensus_coefficients([0.5, 0.6], rho_e, rho_a)
    with pytest.raises(ValueError, match="shape"):
        consensus_coefficients([0.5, 0.5], rho_e, rho_a[:2])
