"""Single-expert IRL on tables: IQ-Learn's objective (Eq. 4) and max-causal-entropy IRL (Eq. 2)."""

import numpy as np
import pytest

from moirl_lite.envs import expert_policy, make_dst
from moirl_lite.tabular import random_momdp, rollout, soft_value_iteration
from moirl_lite.tabular.demos import decision_occupancy
from moirl_lite.tabular.irl import iq_gradient, iq_learn, iq_objective, maxent_irl
from moirl_lite.tabular.moirl import greedy_policy
from moirl_lite.tabular.soft_rl import boltzmann_policy


def soft_expert(seed: int, alpha: float = 1.0):
    mdp = random_momdp(seed, n_states=7, n_actions=3, reward_dim=1, gamma=0.9, n_terminal=1)
    r = np.random.default_rng(seed).normal(size=(7, 3)) * ~mdp.terminal[:, None]
    expert = soft_value_iteration(mdp, r, alpha)
    return mdp, r, expert.policy, decision_occupancy(mdp, expert.policy)


def max_tv(mdp, p, q):
    live = ~mdp.terminal
    return 0.5 * np.abs(p - q)[live].sum(axis=1).max()


@pytest.mark.parametrize("seed", range(3))
def test_iq_gradient_matches_finite_differences(seed):
    mdp, _, _, rho = soft_expert(seed)
    Q = np.random.default_rng(seed + 10).normal(size=rho.shape)
    grad, eps = iq_gradient(mdp, Q, rho, 0.7, 0.3), 1e-6
    for s, a in np.ndindex(*Q.shape):
        E = np.zeros_like(Q)
        E[s, a] = eps
        numeric = (iq_objective(mdp, Q + E, rho, 0.7, 0.3) - iq_objective(mdp, Q - E, rho, 0.7, 0.3)) / (2 * eps)
        assert grad[s, a] == pytest.approx(numeric, abs=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_linear_phi_is_behaviour_cloning(seed):
    mdp, _, _, rho = soft_expert(seed)
    Q = np.random.default_rng(seed).normal(size=rho.shape)
    pi, live = boltzmann_policy(Q, 0.5), ~mdp.terminal
    assert iq_objective(mdp, Q, rho, 0.5, chi2=0.0) == pytest.approx(0.5 * np.sum(rho[live] * np.log(pi[live])))


@pytest.mark.parametrize("seed", range(4))
def test_iq_learn_recovers_a_soft_expert_up_to_shaping(seed):
    mdp, r_true, expert, rho = soft_expert(seed)
    result = iq_learn(mdp, rho, alpha=1.0, chi2=0.0)
    assert max_tv(mdp, result.policy, expert) < 1e-5
    # the recovered reward differs from the truth by a potential-based shaping Φ(s) − γ E[Φ(s')]
    live = ~mdp.terminal
    shaping = (np.eye(mdp.n_states)[:, None, :] - mdp.gamma * mdp.P)[live][:, :, live]  # (live S, A, live S)
    A = shaping.reshape(-1, int(live.sum()))
    diff = (result.reward - r_true)[live].ravel()
    phi, *_ = np.linalg.lstsq(A, diff, rcond=None)
    assert np.abs(A @ phi - diff).max() < 1e-4
    assert np.abs(diff).max() > 1e-2  # and it is not the true reward itself: only shaping-identifiable


def test_chi2_regularizer_trades_imitation_for_small_rewards():
    mdp, _, expert, rho = soft_expert(0)
    tvs = [max_tv(mdp, iq_learn(mdp, rho, 1.0, chi2=c).policy, expert) for c in (0.0, 0.05, 0.5)]
    assert tvs[0] < tvs[1] < tvs[2]
    sizes = [np.abs(iq_learn(mdp, rho, 1.0, chi2=c).reward[~mdp.terminal]).mean() for c in (0.05, 0.5)]
    assert sizes[1] < sizes[0]


@pytest.mark.parametrize("seed", range(3))
def test_maxent_irl_matches_the_expert_occupancy(seed):
    mdp, _, expert, rho = soft_expert(seed)
    result = maxent_irl(mdp, rho, alpha=1.0, step=20.0, iters=600)
    assert result.gaps[-1] < 1e-6 < result.gaps[0]
    assert max_tv(mdp, result.policy, expert) < 1e-5


def test_iq_learn_imitates_the_deep_dst_expert():
    dst = make_dst("convex", 0.99)
    expert = expert_policy(dst, (10, 9))
    result = iq_learn(dst.mdp, decision_occupancy(dst.mdp, expert), alpha=0.1, chi2=0.0, iters=2000)
    path = rollout(dst.mdp, greedy_policy(dst.mdp, result.Q), horizon=100, start=dst.start)
    assert dst.cell(int(path.states[-1])) == (10, 9) and path.length == 19


def test_bad_shapes_are_refused():
    mdp, _, _, rho = soft_expert(0)
    with pytest.raises(ValueError, match="shaped"):
        iq_learn(mdp, rho[:, :2])
    with pytest.raises(ValueError, match="shaped"):
        maxent_irl(mdp, rho.T)
