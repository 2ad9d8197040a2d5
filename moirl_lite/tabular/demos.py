"""Demonstrations on tables: sampled expert trajectories and the occupancy measures IRL matches (Chapters 2-3).

Occupancies here are *decision* occupancies: ρ(s, a) = (1 − γ) Σ_t γ^t P(s_t = s, a_t = a) over the
steps where the agent still acts, i.e. with terminal (absorbing) states left out. The episode is over
there, so no reward is learned on them; every expectation E_ρ[r] in Eq. 2, 4 and 5 runs over these steps.
"""

from __future__ import annotations

import numpy as np

from .mdp import TabularMOMDP, Trajectory, occupancy_measure, rollout


def decision_occupancy(mdp: TabularMOMDP, pi) -> np.ndarray:
    """ρ_π(s, a) on non-terminal states (zero rows on terminal ones); sums to 1 − E[γ^T]."""
    return occupancy_measure(mdp, pi) * (~mdp.terminal)[:, None]


def sample_demonstrations(
    mdp: TabularMOMDP, pi, n: int, horizon: int, rng: np.random.Generator
) -> list[Trajectory]:
    """``n`` episodes of an expert policy, each at most ``horizon`` steps (the env's time limit)."""
    if n < 1:
        raise ValueError(f"Need at least one demonstration, got n={n}.")
    return [rollout(mdp, pi, horizon, rng) for _ in range(n)]


def empirical_occupancy(mdp: TabularMOMDP, trajectories: list[Trajectory]) -> np.ndarray:
    """ρ̂(s, a) = (1 − γ)/N Σ_τ Σ_t γ^t 1[s_t = s, a_t = a], the data's estimate of :func:`decision_occupancy`.

    Unbiased for episodes that end in a terminal state; an episode cut off by the time limit loses the
    (γ^T-small) tail it did not show.
    """
    if not trajectories:
        raise ValueError("No trajectories given.")
    rho = np.zeros((mdp.n_states, mdp.n_actions))
    for tau in trajectories:
        if np.any(tau.states >= mdp.n_states) or np.any(tau.actions >= mdp.n_actions):
            raise ValueError(f"A trajectory leaves the MDP's {mdp.n_states} states / {mdp.n_actions} actions.")
        np.add.at(rho, (tau.states[:-1], tau.actions), mdp.gamma ** np.arange(tau.length))
    return (1.0 - mdp.gamma) * rho / len(trajectories)
