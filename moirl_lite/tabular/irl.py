"""Single-expert inverse RL on tables: max-causal-entropy IRL (Eq. 2) and IQ-Learn's objective (Eq. 4).

Both learn from an expert's (decision) occupancy ρ_e. Max-causal-entropy IRL searches rewards and runs
soft RL in an inner loop; IQ-Learn searches soft Q functions and reads the reward off with the inverse
soft Bellman operator r = T^π Q (Eq. 3), so no inner RL is needed. Chapter 2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .demos import decision_occupancy
from .mdp import TabularMOMDP
from .soft_rl import boltzmann_policy, inverse_soft_bellman, soft_max_value, soft_policy_iteration


@dataclass
class MaxEntIRLResult:
    """The learned reward r[s, a], the soft-optimal policy for it, and the occupancy gap ‖ρ_e − ρ_π‖₁ per step."""

    reward: np.ndarray
    policy: np.ndarray
    gaps: list[float] = field(default_factory=list)


def maxent_irl(
    mdp: TabularMOMDP, rho_expert, alpha: float = 1.0, step: float = 50.0, iters: int = 200,
    lam: float = 0.0, low: float = -np.inf, high: float = np.inf,
) -> MaxEntIRLResult:
    """Max-causal-entropy IRL (Eq. 2, Ziebart et al. 2010) by projected gradient ascent on the reward.

    For ψ(r) = (λ/2)‖r‖² the outer objective max_r min_π −E_{ρπ}[r] − αH(π) + E_{ρe}[r] − ψ(r) is concave
    in r, and by Danskin's theorem its gradient is ρ_e − ρ_{π_r} − λr, with π_r the soft-optimal policy for
    r (the inner minimum, found by soft policy iteration). Rewards are kept in [low, high].
    """
    rho_e = np.asarray(rho_expert, dtype=float)
    if rho_e.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"rho_expert must be shaped (S, A) = ({mdp.n_states}, {mdp.n_actions}), got {rho_e.shape}.")
    r = np.zeros_like(rho_e)
    result = MaxEntIRLResult(reward=r, policy=np.full_like(rho_e, 1.0 / mdp.n_actions))
    for _ in range(iters):
        pi = soft_policy_iteration(mdp, r, alpha).policy
        gap = rho_e - decision_occupancy(mdp, pi)
        result.gaps.append(float(np.abs(gap).sum()))
        r = np.clip(r + step * (gap - lam * r), low, high)
    result.reward, result.policy = r, soft_policy_iteration(mdp, r, alpha).policy
    return result


def chi2_phi(x, coef: float):
    """IQ-Learn's χ² choice φ(x) = x − coef·x² (coef = 1/(4α_χ²); coef = 0 is the linear φ)."""
    return x - coef * x**2


def _iq_value_and_gradient(mdp: TabularMOMDP, Q, rho_expert, alpha: float, chi2: float) -> tuple[float, np.ndarray]:
    Q, rho_e = np.asarray(Q, dtype=float), np.asarray(rho_expert, dtype=float)
    V = soft_max_value(mdp, Q, alpha)
    y = Q - mdp.gamma * (mdp.P @ V)  # T^{π_Q} Q, the reward on every (s, a)
    value = float(np.sum(rho_e * chi2_phi(y, chi2)) - (1 - mdp.gamma) * mdp.p0 @ V)
    w = rho_e * (1 - 2 * chi2 * y)
    inflow = mdp.gamma * np.einsum("sa,sat->t", w, mdp.P) + (1 - mdp.gamma) * mdp.p0
    return value, w - (inflow * ~mdp.terminal)[:, None] * boltzmann_policy(Q, alpha)


def iq_objective(mdp: TabularMOMDP, Q, rho_expert, alpha: float = 1.0, chi2: float = 0.5) -> float:
    """J(π_Q, Q) of Eq. 4 with π_Q = softmax(Q/α) (IQ-Learn's policy for Q) and φ the χ² choice:

        E_{ρe}[φ(Q(s, a) − γ E_{s'}[V(s')])] − (1 − γ) E_{p0}[V(s0)],  V(s) = α log Σ_a exp(Q(s, a)/α).

    With ``chi2 = 0`` (linear φ) this equals α E_{ρe}[log π_Q(a|s)] when ρe is a decision occupancy of
    the MDP: IQ-Learn without its regularizer is behaviour cloning (Garg et al. 2021, §5). Chapter 2.
    """
    return _iq_value_and_gradient(mdp, Q, rho_expert, alpha, chi2)[0]


def iq_gradient(mdp: TabularMOMDP, Q, rho_expert, alpha: float = 1.0, chi2: float = 0.5) -> np.ndarray:
    """∂J/∂Q(s, a) of :func:`iq_objective`, exactly: w − (γ m + (1 − γ) p0)(s) π_Q(a|s) on live states,
    with w = ρe φ'(y) and m(s') = Σ_{s,a} w(s, a) P(s'|s, a)."""
    return _iq_value_and_gradient(mdp, Q, rho_expert, alpha, chi2)[1]


@dataclass
class IQLearnResult:
    """The maximizing soft Q, its policy π_Q, the recovered reward T^{π_Q} Q and the objective per iteration."""

    Q: np.ndarray
    policy: np.ndarray
    reward: np.ndarray
    objective: list[float] = field(default_factory=list)


def iq_learn(
    mdp: TabularMOMDP, rho_expert, alpha: float = 1.0, chi2: float = 0.5, iters: int = 500, tol: float = 1e-12
) -> IQLearnResult:
    """Maximize Eq. 4 over Q for fixed expert data, the policy improved in the loop (π = softmax(Q/α) at
    every evaluation), with L-BFGS on the exact gradient. Returns r = T^π Q (Eq. 3) as the reward."""
    rho_e = np.asarray(rho_expert, dtype=float)
    if rho_e.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"rho_expert must be shaped (S, A) = ({mdp.n_states}, {mdp.n_actions}), got {rho_e.shape}.")
    shape = rho_e.shape
    trace: list[float] = []

    def negative(q):
        value, grad = _iq_value_and_gradient(mdp, q.reshape(shape), rho_e, alpha, chi2)
        trace.append(value)
        return -value, -grad.ravel()

    opt = minimize(negative, np.zeros(rho_e.size), jac=True, method="L-BFGS-B",
                   options={"maxiter": iters, "ftol": tol, "gtol": 1e-10})
    Q = np.where(mdp.terminal[:, None], 0.0, opt.x.reshape(shape))
    pi = boltzmann_policy(Q, alpha)
    return IQLearnResult(Q=Q, policy=pi, reward=inverse_soft_bellman(mdp, Q, pi, alpha), objective=trace)
