"""Soft RL and the inverse soft Bellman operator (Eq. 3) on seeded random MDPs."""

import numpy as np
import pytest

from moirl_lite.envs import make_dst
from moirl_lite.tabular import TabularMOMDP, random_momdp
from moirl_lite.tabular.soft_rl import (
    boltzmann_policy,
    inverse_soft_bellman,
    soft_bellman,
    soft_policy_evaluation,
    soft_value_iteration,
)


def random_mdp(seed: int, gamma: float = 0.9) -> TabularMOMDP:
    return random_momdp(seed, n_states=7, n_actions=3, reward_dim=1, gamma=gamma, n_terminal=1)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("alpha", [0.1, 1.0])
def test_reward_to_soft_q_and_back(seed, alpha):
    mdp = random_mdp(seed)
    r = mdp.R[:, :, 0]
    sol = soft_value_iteration(mdp, r, alpha=alpha)
    np.testing.assert_allclose(inverse_soft_bellman(mdp, sol.Q, sol.policy, alpha), r, atol=1e-8)
    # the Boltzmann policy of Q* is soft-optimal: evaluating it gives Q* back
    Q_pi, _ = soft_policy_evaluation(mdp, r, sol.policy, alpha)
    np.testing.assert_allclose(Q_pi, sol.Q, atol=1e-8)


@pytest.mark.parametrize("seed", range(6))
def test_inverse_operator_is_a_bijection_for_a_fixed_policy(seed):
    mdp = random_mdp(seed)
    rng = np.random.default_rng(seed + 1)
    pi = rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)
    Q = rng.normal(size=(mdp.n_states, mdp.n_actions))
    Q[mdp.terminal] = 0.0
    r = inverse_soft_bellman(mdp, Q, pi)
    Q_back, _ = soft_policy_evaluation(mdp, r, pi)
    np.testing.assert_allclose(Q_back, Q, atol=1e-9)  # T^π is inverted by soft policy evaluation
    Q2 = Q + 1e-3 * rng.normal(size=Q.shape)
    Q2[mdp.terminal] = 0.0
    assert np.max(np.abs(inverse_soft_bellman(mdp, Q2, pi) - r)) > 1e-6  # distinct Q, distinct rewards


def test_soft_bellman_fixed_point_and_vector_q():
    mdp = random_mdp(3)
    rng = np.random.default_rng(0)
    pi = rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)
    r = mdp.R[:, :, 0]
    Q, _ = soft_policy_evaluation(mdp, r, pi, alpha=0.5)
    np.testing.assert_allclose(soft_bellman(mdp, r, Q, pi, alpha=0.5), Q, atol=1e-10)
    Qv = rng.normal(size=(mdp.n_states, mdp.n_actions, 2))
    rv = inverse_soft_bellman(mdp, Qv, pi)
    np.testing.assert_allclose(rv[:, :, 1], inverse_soft_bellman(mdp, Qv[:, :, 1], pi))


def test_low_temperature_soft_optimum_is_the_hard_optimum_on_dst():
    dst = make_dst(gamma=0.99)
    r = dst.mdp.scalarized_reward([0.9, 0.1])
    sol = soft_value_iteration(dst.mdp, r, alpha=1e-3)
    from moirl_lite.tabular import solve_scalarized

    hard = solve_scalarized(dst.mdp, [0.9, 0.1])
    np.testing.assert_allclose(sol.V[~dst.mdp.terminal], hard.V[~dst.mdp.terminal], atol=0.05)
    Q = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 3.0]])  # π(a|s) = exp(Q/α) / Σ_b exp(Q(s,b)/α), by hand
    np.testing.assert_allclose(boltzmann_policy(Q, 0.5), np.exp(2 * Q) / np.exp(2 * Q).sum(1, keepdims=True))
    np.testing.assert_allclose(boltzmann_policy(Q + 700, 0.5), boltzmann_policy(Q, 0.5))  # stable: no overflow


def test_bad_inputs():
    mdp = random_mdp(0)
    with pytest.raises(ValueError, match="alpha"):
        soft_value_iteration(mdp, mdp.R[:, :, 0], alpha=0.0)
    with pytest.raises(ValueError, match="shaped"):
        soft_value_iteration(mdp, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="gamma"):
        soft_value_iteration(mdp.with_gamma(1.0), mdp.R[:, :, 0])
