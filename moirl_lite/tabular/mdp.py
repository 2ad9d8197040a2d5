"""Finite multi-objective MDPs, solved exactly by linear algebra (paper §2).

A :class:`TabularMOMDP` is the tuple (S, A, p0, P, r, γ) of the paper's §2 with a vector reward
r: S × A → R^d. Terminal states are absorbing with zero reward, so the occupancy measure
ρ_π(s, a) = (1 − γ) π(a|s) Σ_t γ^t P(s_t = s | π) is a probability distribution and
E_{ρ_π}[r] = (1 − γ) V_π(p0). Taught in Chapter 1 ("Multi-objective MDPs").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..preferences import validate_preference

_ATOL = 1e-9


@dataclass(frozen=True)
class TabularMOMDP:
    """A finite MOMDP: ``P[s, a, s']``, vector rewards ``R[s, a, :]``, ``p0[s]``, ``gamma``, ``terminal[s]``.

    The constructor checks shapes, that every ``P[s, a]`` and ``p0`` is a distribution, and that
    terminal states are absorbing with zero reward; it raises ``ValueError`` otherwise.
    """

    P: np.ndarray
    R: np.ndarray
    p0: np.ndarray
    gamma: float
    terminal: np.ndarray = field(default=None)  # type: ignore[assignment]
    name: str = "momdp"

    def __post_init__(self) -> None:
        P = np.asarray(self.P, dtype=float)
        R = np.asarray(self.R, dtype=float)
        p0 = np.asarray(self.p0, dtype=float)
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(f"P must be shaped (S, A, S), got {P.shape}.")
        S, A, _ = P.shape
        if R.ndim == 2:
            R = R[:, :, None]
        if R.shape[:2] != (S, A):
            raise ValueError(f"R must be shaped (S, A, d) = ({S}, {A}, d), got {R.shape}.")
        if p0.shape != (S,):
            raise ValueError(f"p0 must be shaped ({S},), got {p0.shape}.")
        if np.any(P < -_ATOL) or not np.allclose(P.sum(axis=2), 1.0, atol=1e-8):
            raise ValueError("Every P[s, a, :] must be a probability distribution.")
        if np.any(p0 < -_ATOL) or not np.isclose(p0.sum(), 1.0, atol=1e-8):
            raise ValueError("p0 must be a probability distribution.")
        if not (0.0 < float(self.gamma) <= 1.0):
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}.")
        term = np.zeros(S, dtype=bool) if self.terminal is None else np.asarray(self.terminal, dtype=bool)
        if term.shape != (S,):
            raise ValueError(f"terminal must be shaped ({S},), got {term.shape}.")
        for s in np.flatnonzero(term):
            if not np.allclose(P[s, :, s], 1.0) or np.any(R[s] != 0.0):
                raise ValueError(f"Terminal state {s} must be absorbing with zero reward.")
        for name, value in (("P", P), ("R", R), ("p0", p0), ("terminal", term)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "gamma", float(self.gamma))

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    @property
    def reward_dim(self) -> int:
        return self.R.shape[2]

    def with_gamma(self, gamma: float) -> TabularMOMDP:
        """The same world under another discount."""
        return TabularMOMDP(self.P, self.R, self.p0, gamma, self.terminal, self.name)

    def scalarized_reward(self, omega) -> np.ndarray:
        """r_ω(s, a) = ωᵀ r(s, a), the linear scalarization of Eq. 1, shaped ``(S, A)``."""
        return self.R @ validate_preference(omega, self.reward_dim)

    def is_deterministic(self) -> bool:
        return bool(np.all((self.P == 0.0) | (self.P == 1.0)))

    def next_state(self) -> np.ndarray:
        """``next[s, a]`` for a deterministic MDP (raises otherwise)."""
        if not self.is_deterministic():
            raise ValueError("next_state() needs deterministic transitions.")
        return self.P.argmax(axis=2)


def check_policy(mdp: TabularMOMDP, pi) -> np.ndarray:
    """Return ``pi`` as an ``(S, A)`` float array after checking each row is a distribution."""
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"A policy must be shaped (S, A) = ({mdp.n_states}, {mdp.n_actions}), got {pi.shape}.")
    if np.any(pi < -_ATOL) or not np.allclose(pi.sum(axis=1), 1.0, atol=1e-8):
        raise ValueError("Every row pi[s, :] must be a probability distribution.")
    return pi


def deterministic_policy(mdp: TabularMOMDP, actions) -> np.ndarray:
    """The one-hot ``(S, A)`` policy that takes ``actions[s]`` in state ``s``."""
    actions = np.asarray(actions, dtype=int)
    pi = np.zeros((mdp.n_states, mdp.n_actions))
    pi[np.arange(mdp.n_states), actions] = 1.0
    return pi


def _require_discount(mdp: TabularMOMDP) -> None:
    if mdp.gamma >= 1.0:
        raise ValueError("Exact evaluation by a linear solve needs gamma < 1; use mdp.with_gamma(0.99).")


def state_transition(mdp: TabularMOMDP, pi) -> np.ndarray:
    """P_π[s, s'] = Σ_a π(a|s) P[s, a, s']."""
    return np.einsum("sa,sat->st", check_policy(mdp, pi), mdp.P)


def policy_evaluation(mdp: TabularMOMDP, pi) -> tuple[np.ndarray, np.ndarray]:
    """Exact vector values of a stochastic policy: ``V[s, :]`` and ``Q[s, a, :]``.

    Solves (I − γ P_π) V = r_π with one linear solve for all d objectives at once, then
    Q = r + γ P V. Taught in Chapter 1.
    """
    _require_discount(mdp)
    pi = check_policy(mdp, pi)
    r_pi = np.einsum("sa,sad->sd", pi, mdp.R)
    V = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * state_transition(mdp, pi), r_pi)
    Q = mdp.R + mdp.gamma * np.einsum("sat,td->sad", mdp.P, V)
    return V, Q


def occupancy_measure(mdp: TabularMOMDP, pi) -> np.ndarray:
    """ρ_π(s, a) = (1 − γ) π(a|s) Σ_t γ^t P(s_t = s | π), the paper's §2 definition, shaped ``(S, A)``.

    The state part solves (I − γ P_πᵀ) d = (1 − γ) p0; ρ sums to one because terminal states absorb.
    """
    _require_discount(mdp)
    pi = check_policy(mdp, pi)
    A = np.eye(mdp.n_states) - mdp.gamma * state_transition(mdp, pi).T
    d = np.linalg.solve(A, (1.0 - mdp.gamma) * mdp.p0)
    return d[:, None] * pi


def vector_return(mdp: TabularMOMDP, pi) -> np.ndarray:
    """The expected discounted vector return E_{s0∼p0}[V_π(s0)] ∈ R^d."""
    V, _ = policy_evaluation(mdp, pi)
    return mdp.p0 @ V


@dataclass(frozen=True)
class Trajectory:
    """One episode: ``states`` (T+1 entries, the last one where it ended), ``actions`` and ``rewards[T, d]``."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool

    @property
    def length(self) -> int:
        return len(self.actions)

    def vector_return(self, gamma: float = 1.0) -> np.ndarray:
        discounts = gamma ** np.arange(self.length)
        return discounts @ self.rewards


def _cdf(p: np.ndarray) -> np.ndarray:
    """Cumulative distributions along the last axis, normalized as ``Generator.choice`` normalizes them."""
    cdf = np.cumsum(p, axis=-1)
    return cdf / cdf[..., -1:]


def _draw(cdf: np.ndarray, rng: np.random.Generator) -> int:
    """``rng.choice(len(p), p=p)`` from p's cdf: the same draw from the same stream, without re-checking p."""
    return int(cdf.searchsorted(rng.random(), side="right"))


def rollout(
    mdp: TabularMOMDP, pi, horizon: int, rng: np.random.Generator | None = None, start: int | None = None
) -> Trajectory:
    """Sample one episode of at most ``horizon`` steps; stops on entering a terminal state.

    With a deterministic policy in a deterministic MDP no ``rng`` is needed.
    """
    pi = check_policy(mdp, pi)
    rng = rng if rng is not None else np.random.default_rng(0)
    pi_cdf, P_cdf = _cdf(pi), _cdf(mdp.P)  # once, not once per step as rng.choice(p=...) would
    s = _draw(_cdf(mdp.p0), rng) if start is None else int(start)
    states, actions, rewards = [s], [], []
    terminated = bool(mdp.terminal[s])
    while not terminated and len(actions) < horizon:
        a = _draw(pi_cdf[s], rng) if pi[s].max() < 1.0 else int(pi[s].argmax())
        s_next = _draw(P_cdf[s, a], rng) if mdp.P[s, a].max() < 1.0 else int(mdp.P[s, a].argmax())
        actions.append(a)
        rewards.append(mdp.R[s, a])
        states.append(s_next)
        s = s_next
        terminated = bool(mdp.terminal[s])
    R = np.array(rewards, dtype=float).reshape(len(actions), mdp.reward_dim)
    return Trajectory(np.array(states), np.array(actions, dtype=int), R, terminated)


def absorption_probabilities(mdp: TabularMOMDP, pi) -> np.ndarray:
    """P(the episode from p0 ends in terminal state t) under π, for every state t (0 for non-terminal).

    Solves the absorbing-chain system on the non-terminal states (no discounting). Raises ``ValueError``
    when π can circle forever among non-terminal states that p0 reaches with positive probability.
    """
    P_pi = state_transition(mdp, pi)
    live = ~mdp.terminal
    A = np.eye(int(live.sum())) - P_pi[np.ix_(live, live)]
    B = P_pi[np.ix_(live, mdp.terminal)]
    try:
        absorb = np.linalg.solve(A.T, mdp.p0[live])  # expected visits to each non-terminal state
    except np.linalg.LinAlgError as err:
        raise ValueError("The policy never terminates from some reachable state.") from err
    out = np.zeros(mdp.n_states)
    out[mdp.terminal] = absorb @ B + mdp.p0[mdp.terminal]
    if not np.isclose(out.sum(), 1.0, atol=1e-8) or np.any(absorb < -1e-8):
        raise ValueError("The policy never terminates from some reachable state.")
    return out


def random_momdp(
    seed: int, n_states: int = 6, n_actions: int = 3, reward_dim: int = 2, gamma: float = 0.9, n_terminal: int = 0
) -> TabularMOMDP:
    """A seeded random MOMDP (Dirichlet transitions, Gaussian rewards) for tests and exercises.

    The last ``n_terminal`` states are terminal (absorbing, zero reward); the start is state 0 when
    there are terminals, a random distribution otherwise.
    """
    rng = np.random.default_rng(seed)
    P = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))
    R = rng.normal(size=(n_states, n_actions, reward_dim))
    terminal = np.arange(n_states) >= n_states - n_terminal
    P[terminal] = np.eye(n_states)[terminal][:, None, :]
    R[terminal] = 0.0
    p0 = np.eye(n_states)[0] if n_terminal else rng.dirichlet(np.ones(n_states))
    return TabularMOMDP(P=P, R=R, p0=p0, gamma=gamma, terminal=terminal, name=f"random-{seed}")


@dataclass(frozen=True)
class EpisodeStatistics:
    """Exact expectations over one episode of at most ``horizon`` steps, undiscounted, as the env reports them."""

    vector_return: np.ndarray
    length: float
    end_state: np.ndarray  # P(the episode is in state s when it ends), terminal or cut off by the horizon


def episode_statistics(mdp: TabularMOMDP, pi, horizon: int) -> EpisodeStatistics:
    """Expected undiscounted vector return and episode length of π under a time limit, by propagating p0.

    Exact for stochastic policies (no sampling): this is how Chapter 3 scores agents and experts.
    """
    pi = check_policy(mdp, pi)
    live = ~mdp.terminal
    d = mdp.p0.astype(float)
    ret, length = np.zeros(mdp.reward_dim), 0.0
    for _ in range(horizon):
        moving = d * live
        length += moving.sum()
        ret += np.einsum("s,sa,sad->d", moving, pi, mdp.R)
        d = np.einsum("s,sa,sat->t", moving, pi, mdp.P) + d * mdp.terminal
    return EpisodeStatistics(vector_return=ret, length=float(length), end_state=d)
