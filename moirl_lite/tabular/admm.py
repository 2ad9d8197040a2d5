"""Reward consensus by ADMM (paper §4.1, Eq. 5), with cvxpy reward subproblems and a closed form.

Each expert i contributes the linear objective ω_iᵀ(E_{ρ_{e_i}}[r] − E_{ρ_i}[r]) = ⟨c_i, r⟩ over vector
rewards r[s, a, :], with c_i[s, a, :] = ω_i (ρ_{e_i}(s, a) − ρ_i(s, a)). Eq. 5 alternates

    r_i ← argmax_{r ∈ ℛ} ⟨c_i, r⟩ − ψ(r) − (ρ/2)‖r − r̄ + u_i‖²,   r̄ ← mean_i r_i,   u_i ← u_i + r_i − r̄.

The reward set ℛ is the box [low, high]^{S×A×d}; it keeps each subproblem bounded (a linear objective
alone has no maximizer). ψ(r) = (λ/2)‖r‖² is the reward regularizer; λ = 0 gives the plain linear
objective of Eq. 5, whose maximizers are bang-bang (every entry at a bound). Because the box and ψ are
separable, the subproblem has the closed form clip((c + ρ v)/(λ + ρ), low, high) with v = r̄ − u_i; the
cvxpy version is the same problem in DPP form, built once and re-solved with new parameters. Chapter 3.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from ..preferences import validate_preference


def consensus_coefficients(omega, rho_expert: np.ndarray, rho_agent: np.ndarray) -> np.ndarray:
    """c[s, a, :] = ω (ρ_e(s, a) − ρ_π(s, a)): the linear objective of expert i in Eq. 5."""
    rho_expert, rho_agent = np.asarray(rho_expert, dtype=float), np.asarray(rho_agent, dtype=float)
    if rho_expert.shape != rho_agent.shape or rho_expert.ndim != 2:
        raise ValueError(f"Occupancy measures must share one (S, A) shape, got {rho_expert.shape} and {rho_agent.shape}.")
    w = validate_preference(omega)
    return (rho_expert - rho_agent)[:, :, None] * w[None, None, :]


def reward_update_closed_form(c, v, penalty: float, lam: float, low: float, high: float) -> np.ndarray:
    """argmax_{low ≤ r ≤ high} ⟨c, r⟩ − (λ/2)‖r‖² − (ρ/2)‖r − v‖², elementwise (ρ = ``penalty``)."""
    return np.clip((np.asarray(c) + penalty * np.asarray(v)) / (lam + penalty), low, high)


# Defaults are loose for these solvers' usual use; the closed-form agreement (1e-5) needs tighter ones.
TIGHT_TOLERANCES = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "OSQP": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polish": True},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9},
}


class RewardSubproblem:
    """The reward update of Eq. 5 as a cvxpy problem in DPP form: built once, re-solved cheaply.

    ``c`` and ``v`` (= r̄ − u_i) are parameters; ``solve(c, v)`` sets them and re-solves with ``solver``
    (any installed cvxpy solver: CLARABEL, OSQP, SCS, ...).
    """

    def __init__(self, shape: tuple[int, ...], penalty: float, lam: float, low: float, high: float,
                 solver: str = "CLARABEL", solver_options: dict | None = None):
        if penalty <= 0 or lam < 0 or not low < high:
            raise ValueError("Need penalty > 0, lam >= 0 and low < high.")
        self.shape, self.solver = tuple(shape), solver
        self.solver_options = TIGHT_TOLERANCES.get(solver, {}) if solver_options is None else solver_options
        size = int(np.prod(shape))
        self.c = cp.Parameter(size)
        self.v = cp.Parameter(size)
        self.r = cp.Variable(size)
        objective = self.c @ self.r - (lam / 2) * cp.sum_squares(self.r) - (penalty / 2) * cp.sum_squares(self.r - self.v)
        self.problem = cp.Problem(cp.Maximize(objective), [self.r >= low, self.r <= high])
        assert self.problem.is_dpp()

    def solve(self, c, v) -> np.ndarray:
        self.c.value = np.asarray(c, dtype=float).ravel()
        self.v.value = np.asarray(v, dtype=float).ravel()
        self.problem.solve(solver=self.solver, **self.solver_options)
        if self.problem.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"Reward subproblem ended with status {self.problem.status!r} ({self.solver}).")
        return np.asarray(self.r.value).reshape(self.shape)


@dataclass
class ADMMResult:
    """The consensus reward r̄, each expert's r_i and scaled dual u_i, and Boyd et al.'s residuals per iteration."""

    r_bar: np.ndarray
    rewards: np.ndarray
    duals: np.ndarray
    primal_residuals: list[float] = field(default_factory=list)
    dual_residuals: list[float] = field(default_factory=list)
    converged: bool = False

    @property
    def iterations(self) -> int:
        return len(self.primal_residuals)


def consensus_admm(
    coefficients,
    penalty: float = 1.0,
    lam: float = 0.0,
    low: float = -1.0,
    high: float = 1.0,
    r_bar: np.ndarray | None = None,
    duals: np.ndarray | None = None,
    max_iter: int = 500,
    eps_abs: float = 1e-6,
    eps_rel: float = 1e-5,
    method: str = "closed_form",
    solver: str = "CLARABEL",
) -> ADMMResult:
    """Run Eq. 5 for fixed occupancy measures until Boyd et al. (2011, §3.3) declare convergence.

    ``coefficients[i]`` is expert i's c_i (see :func:`consensus_coefficients`). Primal residual
    ‖(r_i − r̄)_i‖, dual residual ρ√n‖r̄^k − r̄^{k−1}‖; stop when both fall below
    √(n p)·eps_abs + eps_rel·(scale). ``r_bar``/``duals`` warm-start from an earlier round.
    ``method`` is ``"closed_form"`` or ``"cvxpy"``.
    """
    C = np.asarray(coefficients, dtype=float)
    n, shape = C.shape[0], C.shape[1:]
    p = int(np.prod(shape))
    r_bar = np.zeros(shape) if r_bar is None else np.array(r_bar, dtype=float)
    U = np.zeros_like(C) if duals is None else np.array(duals, dtype=float)
    if method == "cvxpy":
        sub = RewardSubproblem(shape, penalty, lam, low, high, solver)
        update = sub.solve
    elif method == "closed_form":
        def update(c, v):
            return reward_update_closed_form(c, v, penalty, lam, low, high)
    else:
        raise ValueError(f"Unknown method {method!r}; use 'closed_form' or 'cvxpy'.")
    result = ADMMResult(r_bar=r_bar, rewards=np.repeat(r_bar[None], n, axis=0), duals=U)
    for _ in range(max_iter):
        R = np.stack([update(C[i], r_bar - U[i]) for i in range(n)])
        r_bar_old, r_bar = r_bar, R.mean(axis=0)
        U = U + R - r_bar
        primal = float(np.sqrt(np.sum((R - r_bar) ** 2)))
        dual = float(penalty * np.sqrt(n) * np.linalg.norm(r_bar - r_bar_old))
        result.primal_residuals.append(primal)
        result.dual_residuals.append(dual)
        eps_pri = np.sqrt(n * p) * eps_abs + eps_rel * max(np.linalg.norm(R), np.sqrt(n) * np.linalg.norm(r_bar))
        eps_dual = np.sqrt(n * p) * eps_abs + eps_rel * penalty * np.linalg.norm(U)
        if primal <= eps_pri and dual <= eps_dual:
            result.converged = True
            break
    result.r_bar, result.rewards, result.duals = r_bar, R, U
    return result
