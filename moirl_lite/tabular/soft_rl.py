"""Maximum-entropy (soft) RL on tables, and the inverse soft Bellman operator (paper §2, Eq. 3).

With temperature α, the soft value of a policy is V^π(s) = E_{a∼π}[Q(s, a) − α log π(a|s)] and the soft
Bellman operator is (B^π_r Q)(s, a) = r(s, a) + γ E_{s'}[V^π(s')]. The inverse operator
(T^π Q)(s, a) = Q(s, a) − γ E_{s'}[V^π(s')] (Eq. 3, α = 1 in the paper) turns a Q function into the reward
it is the soft Q function of. Terminal states make no decisions: their soft value is 0. Taught in
Chapter 2 ("Inverse RL and IQ-Learn, exactly").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp, softmax

from .mdp import TabularMOMDP, check_policy, state_transition


@dataclass(frozen=True)
class SoftSolution:
    """Soft-optimal ``Q[s, a]``, ``V[s]`` and the Boltzmann policy ``policy[s, a] ∝ exp(Q/α)``."""

    Q: np.ndarray
    V: np.ndarray
    policy: np.ndarray
    iterations: int


def _check_reward(mdp: TabularMOMDP, reward) -> np.ndarray:
    r = np.asarray(reward, dtype=float)
    if r.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"A scalar reward must be shaped (S, A) = ({mdp.n_states}, {mdp.n_actions}), got {r.shape}.")
    return r


def boltzmann_policy(Q: np.ndarray, alpha: float) -> np.ndarray:
    """π(a|s) ∝ exp(Q(s, a)/α), computed stably."""
    return softmax(np.asarray(Q, dtype=float) / alpha, axis=1)


def soft_value(mdp: TabularMOMDP, Q: np.ndarray, pi, alpha: float) -> np.ndarray:
    """V^π(s) = Σ_a π(a|s) (Q(s, a) − α log π(a|s)), zero at terminal states."""
    pi = check_policy(mdp, pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        neg_log = np.where(pi > 0, -np.log(np.where(pi > 0, pi, 1.0)), 0.0)
    V = np.sum(pi * (Q + alpha * neg_log), axis=1)
    return np.where(mdp.terminal, 0.0, V)


def soft_max_value(mdp: TabularMOMDP, Q, alpha: float) -> np.ndarray:
    """V(s) = α log Σ_a exp(Q(s, a)/α), the soft value of the Boltzmann policy of Q; zero at terminal states."""
    return np.where(mdp.terminal, 0.0, alpha * logsumexp(np.asarray(Q, dtype=float) / alpha, axis=1))


def soft_value_iteration(
    mdp: TabularMOMDP, reward, alpha: float = 1.0, tol: float = 1e-12, max_iter: int = 1_000_000
) -> SoftSolution:
    """Soft-optimal values for a scalar reward ``r[s, a]``: Q = r + γ P V, V = α logΣ_a exp(Q/α).

    Iterates the soft Bellman optimality operator (a γ-contraction) to ``tol``; needs γ < 1.
    """
    if mdp.gamma >= 1.0:
        raise ValueError("Soft value iteration needs gamma < 1.")
    if alpha <= 0:
        raise ValueError(f"The temperature alpha must be positive, got {alpha}.")
    r = _check_reward(mdp, reward)
    V = np.zeros(mdp.n_states)
    for k in range(1, max_iter + 1):
        Q = r + mdp.gamma * (mdp.P @ V)
        V_new = soft_max_value(mdp, Q, alpha)
        done = np.max(np.abs(V_new - V)) < tol
        V = V_new
        if done:
            break
    Q = r + mdp.gamma * (mdp.P @ V)
    return SoftSolution(Q=Q, V=V, policy=boltzmann_policy(Q, alpha), iterations=k)


def soft_policy_iteration(
    mdp: TabularMOMDP, reward, alpha: float = 1.0, tol: float = 1e-10, max_iter: int = 1000
) -> SoftSolution:
    """The same soft optimum as :func:`soft_value_iteration`, by soft policy iteration (Haarnoja et al., 2018).

    Alternates exact soft policy evaluation (one linear solve) with the Boltzmann improvement
    π ← softmax(Q/α) until π changes by less than ``tol``. On Deep Sea Treasure at γ = 0.99 it needs
    about a dozen solves where value iteration needs thousands of sweeps (``benchmarks/bench_soft_rl.py``).
    """
    if alpha <= 0:
        raise ValueError(f"The temperature alpha must be positive, got {alpha}.")
    pi = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    for k in range(1, max_iter + 1):
        Q, V = soft_policy_evaluation(mdp, reward, pi, alpha)
        improved = boltzmann_policy(Q, alpha)
        done = np.max(np.abs(improved - pi)) < tol
        pi = improved
        if done:
            break
    Q, V = soft_policy_evaluation(mdp, reward, pi, alpha)
    return SoftSolution(Q=Q, V=V, policy=boltzmann_policy(Q, alpha), iterations=k)


def soft_policy_evaluation(mdp: TabularMOMDP, reward, pi, alpha: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The soft Q and V of a fixed policy, exactly: the fixed point Q = B^π_r Q by one linear solve."""
    if mdp.gamma >= 1.0:
        raise ValueError("Exact soft policy evaluation needs gamma < 1.")
    r = _check_reward(mdp, reward)
    pi = check_policy(mdp, pi)
    live = ~mdp.terminal
    # V = Π(r + γ P V) + α H(π), with V = 0 on terminal states
    entropy = soft_value(mdp, np.zeros_like(r), pi, alpha)
    r_pi = np.where(live, np.sum(pi * r, axis=1), 0.0) + entropy
    P_pi = state_transition(mdp, pi) * live[:, None]
    V = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, r_pi)
    Q = r + mdp.gamma * (mdp.P @ V)
    return Q, V


def soft_bellman(mdp: TabularMOMDP, reward, Q, pi, alpha: float = 1.0) -> np.ndarray:
    """(B^π_r Q)(s, a) = r(s, a) + γ E_{s'∼P(·|s,a)}[V^π(s')] (paper §2)."""
    r = _check_reward(mdp, reward)
    return r + mdp.gamma * (mdp.P @ soft_value(mdp, np.asarray(Q, dtype=float), pi, alpha))


def inverse_soft_bellman(mdp: TabularMOMDP, Q, pi, alpha: float = 1.0) -> np.ndarray:
    """(T^π Q)(s, a) = Q(s, a) − γ E_{s'∼P(·|s,a)}[V^π(s')], the reward that Q is the soft Q function of (Eq. 3).

    Works on scalar ``Q[s, a]`` and on vector ``Q[s, a, d]`` (one critic per objective, as MOIQ's Eq. 6).
    """
    Q = np.asarray(Q, dtype=float)
    if Q.shape[:2] != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"Q must be shaped (S, A[, d]) with S, A = {mdp.n_states}, {mdp.n_actions}; got {Q.shape}.")
    if Q.ndim == 3:
        return np.stack([inverse_soft_bellman(mdp, Q[:, :, j], pi, alpha) for j in range(Q.shape[2])], axis=2)
    return Q - mdp.gamma * (mdp.P @ soft_value(mdp, Q, pi, alpha))
