import itertools

import numpy as np
import pytest

from moirl_lite import tabular
from moirl_lite.tabular import (
    TabularMOMDP,
    deterministic_policy,
    occupancy_measure,
    pareto_front,
    policy_evaluation,
    rollout,
    solve_scalarized,
    vector_return,
)


def random_momdp(seed: int, S: int = 6, A: int = 3, d: int = 2, gamma: float = 0.9) -> TabularMOMDP:
    return tabular.random_momdp(seed, n_states=S, n_actions=A, reward_dim=d, gamma=gamma)


def random_policy(seed: int, S: int, A: int) -> np.ndarray:
    return np.random.default_rng(seed + 100).dirichlet(np.ones(A), size=S)


@pytest.mark.parametrize("seed", range(5))
def test_policy_evaluation_is_the_bellman_fixed_point(seed):
    mdp = random_momdp(seed)
    pi = random_policy(seed, mdp.n_states, mdp.n_actions)
    V, Q = policy_evaluation(mdp, pi)
    # iterate the Bellman expectation operator from zero: it converges to the same vector values
    V_it = np.zeros_like(V)
    for _ in range(2000):
        V_it = np.einsum("sa,sad->sd", pi, mdp.R + mdp.gamma * np.einsum("sat,td->sad", mdp.P, V_it))
    np.testing.assert_allclose(V, V_it, atol=1e-10)
    np.testing.assert_allclose(np.einsum("sa,sad->sd", pi, Q), V, atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_occupancy_measure_matches_the_power_series_and_returns(seed):
    mdp = random_momdp(seed)
    pi = random_policy(seed, mdp.n_states, mdp.n_actions)
    rho = occupancy_measure(mdp, pi)
    assert rho.shape == (mdp.n_states, mdp.n_actions)
    np.testing.assert_allclose(rho.sum(), 1.0, atol=1e-12)
    # (1 - γ) Σ_t γ^t P(s_t = s) π(a|s), summed explicitly
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    dist, series = mdp.p0.copy(), np.zeros(mdp.n_states)
    for t in range(600):
        series += (1 - mdp.gamma) * mdp.gamma**t * dist
        dist = dist @ P_pi
    np.testing.assert_allclose(rho, series[:, None] * pi, atol=1e-12)
    # E_ρ[r] = (1 - γ) E_{p0}[V]
    np.testing.assert_allclose(np.einsum("sa,sad->d", rho, mdp.R), (1 - mdp.gamma) * vector_return(mdp, pi), atol=1e-10)


def test_monte_carlo_agrees_with_exact_return():
    mdp = random_momdp(7, gamma=0.8)
    pi = random_policy(7, mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(0)
    returns = np.array([rollout(mdp, pi, horizon=80, rng=rng).vector_return(mdp.gamma) for _ in range(4000)])
    stderr = returns.std(axis=0) / np.sqrt(len(returns))
    assert np.all(np.abs(returns.mean(axis=0) - vector_return(mdp, pi)) < 4 * stderr)


@pytest.mark.parametrize("seed", range(3))
def test_scalarized_value_iteration_beats_every_deterministic_policy(seed):
    mdp = random_momdp(seed, S=4, A=2)
    omega = np.array([0.3, 0.7])
    sol = solve_scalarized(mdp, omega)
    best = max(
        vector_return(mdp, deterministic_policy(mdp, acts)) @ omega
        for acts in itertools.product(range(mdp.n_actions), repeat=mdp.n_states)
    )
    assert np.isclose(vector_return(mdp, sol.policy) @ omega, best, atol=1e-8)
    assert np.isclose(mdp.p0 @ sol.V, best, atol=1e-8)


def test_pareto_front_on_a_chain_with_a_detour():
    # states: 0 start, 1 middle, 2 goal A (terminal), 3 goal B (terminal)
    # from 0: a0 -> A paying [1, -1]; a1 -> 1 paying [0, -1]; from 1: a0 -> B paying [5, -1]; a1 stays
    S, A = 4, 2
    P = np.zeros((S, A, S))
    R = np.zeros((S, A, 2))
    P[0, 0, 2], R[0, 0] = 1, [1, -1]
    P[0, 1, 1], R[0, 1] = 1, [0, -1]
    P[1, 0, 3], R[1, 0] = 1, [5, -1]
    P[1, 1, 1], R[1, 1] = 1, [0, -1]
    P[2, :, 2] = P[3, :, 3] = 1
    mdp = TabularMOMDP(P=P, R=R, p0=np.eye(S)[0], gamma=1.0, terminal=[False, False, True, True])
    np.testing.assert_allclose(pareto_front(mdp, horizon=50), [[1, -1], [5, -2]])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(P=np.ones((2, 1, 2)), R=np.zeros((2, 1, 2)), p0=[1, 0], gamma=0.9), "probability distribution"),
        (dict(P=np.ones((2, 1, 2)) / 2, R=np.zeros((3, 1, 2)), p0=[1, 0], gamma=0.9), "R must be shaped"),
        (dict(P=np.ones((2, 1, 2)) / 2, R=np.zeros((2, 1, 2)), p0=[1, 0], gamma=1.5), "gamma"),
        (dict(P=np.ones((2, 1, 2)) / 2, R=np.zeros((2, 1, 2)), p0=[1, 0], gamma=0.9, terminal=[True, False]), "absorbing"),
    ],
)
def test_bad_models_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TabularMOMDP(**kwargs)


def test_bad_policies_and_undiscounted_solves_are_rejected():
    mdp = random_momdp(0)
    with pytest.raises(ValueError, match="shaped"):
        policy_evaluation(mdp, np.ones((2, 2)) / 2)
    with pytest.raises(ValueError, match="distribution"):
        occupancy_measure(mdp, np.ones((mdp.n_states, mdp.n_actions)))
    with pytest.raises(ValueError, match="gamma < 1"):
        vector_return(mdp.with_gamma(1.0), random_policy(0, mdp.n_states, mdp.n_actions))
    with pytest.raises(ValueError, match="horizon"):
        solve_scalarized(mdp.with_gamma(1.0), [0.5, 0.5])


def test_absorption_probabilities_reject_a_policy_that_never_ends():
    from moirl_lite.envs import make_dst
    from moirl_lite.tabular import absorption_probabilities

    dst = make_dst()
    always_up = deterministic_policy(dst.mdp, np.zeros(dst.mdp.n_states, dtype=int))
    with pytest.raises(ValueError, match="never terminates"):
        absorption_probabilities(dst.mdp, always_up)
