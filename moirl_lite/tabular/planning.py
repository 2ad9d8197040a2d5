"""Planning in a known finite MOMDP: the scalarized optimum (Eq. 1) and the exact Pareto front.

Taught in Chapter 1 ("Multi-objective MDPs").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..metrics import pareto_filter
from .mdp import TabularMOMDP, deterministic_policy


@dataclass(frozen=True)
class ScalarizedSolution:
    """Optimal scalarized values ``Q[s, a]``, ``V[s]`` and a greedy deterministic ``policy[s, a]``."""

    Q: np.ndarray
    V: np.ndarray
    policy: np.ndarray
    iterations: int


def solve_scalarized(
    mdp: TabularMOMDP, omega, horizon: int | None = None, tol: float = 1e-10, max_iter: int = 1_000_000
) -> ScalarizedSolution:
    """Value iteration on the scalarized reward r_ω = ωᵀr (Eq. 1).

    Without a ``horizon`` (γ < 1 only) it iterates to ``tol`` (sup-norm change). With a ``horizon``
    (required when γ = 1) it runs exactly that many backups: the optimal ``horizon``-step value, whose
    greedy policy is optimal for an episode of that length started now. Ties go to the lowest action index.
    """
    r = mdp.scalarized_reward(omega)
    if mdp.gamma >= 1.0 and horizon is None:
        raise ValueError("Undiscounted value iteration needs a horizon (the episode's time limit).")
    limit = horizon if horizon is not None else max_iter
    V = np.zeros(mdp.n_states)
    Q = r.copy()
    for k in range(1, limit + 1):
        Q = r + mdp.gamma * mdp.P @ V
        V_new = Q.max(axis=1)
        delta = np.max(np.abs(V_new - V))
        V = V_new
        if horizon is None and delta < tol:
            break
    return ScalarizedSolution(Q=Q, V=V, policy=deterministic_policy(mdp, Q.argmax(axis=1)), iterations=k)


def pareto_front(mdp: TabularMOMDP, horizon: int, decimals: int = 9) -> np.ndarray:
    """The exact Pareto front of expected vector returns from the start state, for deterministic MDPs.

    Set-valued (Pareto) value iteration (White, 1982): V_{k+1}(s) = ND(∪_a {r(s, a) + γ v : v ∈ V_k(s')})
    with V(terminal) = {0}, iterated for ``horizon`` steps or until no set changes. Works for γ = 1,
    where it gives the undiscounted front of episodes of at most ``horizon`` steps. Rows are sorted by
    the first objective.
    """
    if not mdp.is_deterministic():
        raise ValueError("pareto_front() enumerates returns exactly and needs deterministic transitions.")
    starts = np.flatnonzero(mdp.p0)
    if len(starts) != 1:
        raise ValueError("pareto_front() needs a single start state.")
    nxt = mdp.next_state()
    zero = np.zeros((1, mdp.reward_dim))
    sets = [zero for _ in range(mdp.n_states)]
    for _ in range(horizon):
        new_sets = []
        for s in range(mdp.n_states):
            if mdp.terminal[s]:
                new_sets.append(zero)
                continue
            candidates = np.concatenate([mdp.R[s, a] + mdp.gamma * sets[nxt[s, a]] for a in range(mdp.n_actions)])
            new_sets.append(np.unique(pareto_filter(candidates).round(decimals), axis=0))
        changed = any(a.shape != b.shape or not np.array_equal(a, b) for a, b in zip(new_sets, sets))
        sets = new_sets
        if not changed:
            break
    front = sets[int(starts[0])]
    return front[np.argsort(front[:, 0])]
