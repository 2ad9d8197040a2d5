"""MOIRL on tables: rounds of reward consensus (Eq. 5) and soft RL, and transfer to unseen ω (paper §4.1).

One *round* (the paper's Figure 2) is

1. ADMM on the vector reward: each expert i brings c_i = ω_i (ρ_{e_i} − ρ_i) (Eq. 5's linear objective,
   with ρ_i the occupancy of agent i from the last round), and ADMM returns the consensus reward r̄;
2. soft RL: agent i solves its scalarized problem ω_iᵀ r̄ with temperature α (soft policy iteration);
3. its new occupancy ρ_i enters the next round.

Eq. 5 with the plain linear objective is a best response: ADMM drives every reward entry to a bound of
the box ℛ, and the agents flip between bang-bang rewards from round to round. Our reward regularizer is
proximal, ψ_k(r) = ‖r − r̄^{k−1}‖² / (2η): each round moves the reward by at most a step η along the
experts' occupancy gaps, which is max-causal-entropy IRL's gradient ascent (Eq. 2) with a consensus
constraint. ``step=None`` switches ψ off and reproduces the oscillation. Chapter 3.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..envs.dst import TIME_LIMIT, DeepSeaTreasure, expert_policy, target_treasure
from ..metrics import normalized_return
from ..preferences import validate_preferences
from .admm import consensus_admm, consensus_coefficients
from .demos import decision_occupancy, empirical_occupancy, sample_demonstrations
from .mdp import TabularMOMDP, Trajectory, check_policy, deterministic_policy, episode_statistics
from .soft_rl import soft_policy_iteration


@dataclass(frozen=True)
class MOIRLConfig:
    """Settings of :func:`moirl`. The defaults converge on Deep Sea Treasure (Chapter 3 shows the map).

    ``step`` is η of the proximal ψ (None: no ψ, Eq. 5 as written); ``alpha`` the soft-RL temperature;
    ``penalty`` ADMM's ρ; rewards live in the box [``low``, ``high``]; ``init_reward`` fills r̄⁰
    (pessimistic: a step nobody has demonstrated is as bad as the box allows).
    """

    rounds: int = 10
    alpha: float = 0.4
    step: float | None = 100.0
    penalty: float = 0.01
    admm_iters: int = 200
    low: float = -1.0
    high: float = 1.0
    init_reward: float = -1.0
    method: str = "closed_form"
    solver: str = "CLARABEL"
    horizon: int = TIME_LIMIT

    def __post_init__(self) -> None:
        if self.rounds < 1 or self.admm_iters < 1:
            raise ValueError("Need at least one round and one ADMM iteration.")
        if self.alpha <= 0 or self.penalty <= 0 or (self.step is not None and self.step <= 0):
            raise ValueError("alpha, penalty and step must be positive.")
        if not self.low <= self.init_reward <= self.high:
            raise ValueError("init_reward must lie in [low, high].")


@dataclass(frozen=True)
class RoundRecord:
    """What one round left: per agent the exact undiscounted vector return, episode length and end state
    of its greedy policy (how a trained agent is deployed), the same for the soft policy it trains (α > 0
    wanders, so it scores lower); ADMM's residuals; how far the consensus reward moved."""

    vector_returns: np.ndarray  # (n, d), greedy policy
    lengths: np.ndarray  # (n,), greedy policy
    end_states: np.ndarray  # (n,) most likely state the greedy episode ends in
    primal_residuals: list[float]
    dual_residuals: list[float]
    admm_converged: bool
    reward_change: float
    soft_vector_returns: np.ndarray | None = None  # (n, d), the soft (Boltzmann) policy soft RL returns
    soft_lengths: np.ndarray | None = None  # (n,)


@dataclass
class MOIRLResult:
    """The consensus reward r̄[s, a, d], each agent's soft and greedy policy, and the per-round history."""

    reward: np.ndarray
    preferences: np.ndarray
    policies: list[np.ndarray]
    greedy_policies: list[np.ndarray]
    history: list[RoundRecord] = field(default_factory=list)

    def scalarized_returns(self, policy: str = "greedy") -> np.ndarray:
        """ω_iᵀ G_i per round and agent, shaped (rounds, n), of the ``greedy`` or the ``soft`` policy."""
        return np.array([np.sum(_of(rec, policy)[0] * self.preferences, axis=1) for rec in self.history])

    def lengths(self, policy: str = "greedy") -> np.ndarray:
        """Expected episode length per round and agent, of the ``greedy`` or the ``soft`` policy."""
        return np.array([_of(rec, policy)[1] for rec in self.history])


def _of(rec: RoundRecord, policy: str) -> tuple[np.ndarray, np.ndarray]:
    """A round's (vector returns, lengths) of the ``greedy`` or the ``soft`` policy."""
    if policy == "greedy":
        return rec.vector_returns, rec.lengths
    if policy == "soft":
        return rec.soft_vector_returns, rec.soft_lengths
    raise ValueError(f"policy must be 'greedy' or 'soft', got {policy!r}.")


def greedy_policy(mdp: TabularMOMDP, Q: np.ndarray) -> np.ndarray:
    """The deterministic policy argmax_a Q(s, a): how a trained soft agent is deployed and scored."""
    return deterministic_policy(mdp, np.asarray(Q).argmax(axis=1))


def _solve_and_score(mdp: TabularMOMDP, scalar_reward: np.ndarray, alpha: float, horizon: int):
    """Soft RL on one scalarized reward, then the exact episode statistics of its greedy policy."""
    solution = soft_policy_iteration(mdp, scalar_reward, alpha=alpha)
    greedy = greedy_policy(mdp, solution.Q)
    return solution.policy, greedy, episode_statistics(mdp, greedy, horizon)


def moirl(
    mdp: TabularMOMDP,
    preferences,
    expert_occupancies,
    config: MOIRLConfig = MOIRLConfig(),
    initial_policies: list[np.ndarray] | None = None,
) -> MOIRLResult:
    """Learn one consensus vector reward from n experts and n agents trained on it (Eq. 5 + soft RL).

    ``expert_occupancies[i]`` is ρ_{e_i} (exact or :func:`empirical_occupancy` of demonstrations) of the
    expert with preference ``preferences[i]``; ``initial_policies`` are the π_i⁰ (uniform if None).
    """
    W = validate_preferences(preferences, dim=mdp.reward_dim)
    rho_e = [np.asarray(r, dtype=float) for r in expert_occupancies]
    if len(rho_e) != len(W) or any(r.shape != (mdp.n_states, mdp.n_actions) for r in rho_e):
        raise ValueError(f"Need one (S, A) = ({mdp.n_states}, {mdp.n_actions}) occupancy per preference ({len(W)}).")
    if initial_policies is None:
        initial_policies = [np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)] * len(W)
    rho = [decision_occupancy(mdp, check_policy(mdp, pi)) for pi in initial_policies]
    r_bar = np.full((mdp.n_states, mdp.n_actions, mdp.reward_dim), config.init_reward)
    duals, history = None, []
    for _ in range(config.rounds):
        C = np.stack([consensus_coefficients(w, re, ra) for w, re, ra in zip(W, rho_e, rho)])
        lam = 0.0
        if config.step is not None:  # ψ_k(r) = ‖r − r̄‖²/(2η): a linear term plus a curvature 1/η
            C, lam = C + r_bar[None] / config.step, 1.0 / config.step
        admm = consensus_admm(C, penalty=config.penalty, lam=lam, low=config.low, high=config.high,
                              r_bar=r_bar, duals=duals, max_iter=config.admm_iters,
                              method=config.method, solver=config.solver)
        if not np.all(np.isfinite(admm.r_bar)):
            raise FloatingPointError("The consensus reward is no longer finite; lower the step or raise the penalty.")
        change = float(np.linalg.norm(admm.r_bar - r_bar))
        r_bar, duals = admm.r_bar, admm.duals
        policies, greedy, stats = zip(*(_solve_and_score(mdp, r_bar @ w, config.alpha, config.horizon) for w in W))
        rho = [decision_occupancy(mdp, pi) for pi in policies]
        soft = [episode_statistics(mdp, pi, config.horizon) for pi in policies]
        history.append(RoundRecord(
            vector_returns=np.array([s.vector_return for s in stats]),
            lengths=np.array([s.length for s in stats]),
            end_states=np.array([int(np.argmax(s.end_state)) for s in stats]),
            primal_residuals=admm.primal_residuals,
            dual_residuals=admm.dual_residuals,
            admm_converged=admm.converged,
            reward_change=change,
            soft_vector_returns=np.array([s.vector_return for s in soft]),
            soft_lengths=np.array([s.length for s in soft]),
        ))
    return MOIRLResult(reward=r_bar, preferences=W, policies=list(policies), greedy_policies=list(greedy),
                       history=history)


@dataclass(frozen=True)
class TransferOutcome:
    """Where the greedy agent for preference ω ends, and its exact undiscounted vector return and length."""

    omega: np.ndarray
    end_state: int
    vector_return: np.ndarray
    length: float


def transfer(mdp: TabularMOMDP, reward: np.ndarray, preferences, alpha: float,
             horizon: int = TIME_LIMIT) -> list[TransferOutcome]:
    """Solve soft RL on ωᵀ r for preferences never trained on (the paper's sweep) and score the greedy agents."""
    outcomes = []
    for w in validate_preferences(preferences, dim=mdp.reward_dim):
        _, _, stats = _solve_and_score(mdp, np.asarray(reward) @ w, alpha, horizon)
        outcomes.append(TransferOutcome(w, int(np.argmax(stats.end_state)), stats.vector_return, stats.length))
    return outcomes


def identifiable_targets(preferences, targets, sweep) -> list[set]:
    """What demonstrations at a few two-objective preferences say about the choice at each sweep ω (Chapter 3.6).

    The optimal treasure is monotone in ω₁ under a linear utility, so between two demonstrated preferences any
    of their two treasures can be right: only a choice outside that bracket contradicts the data. At a
    demonstrated ω, or beyond the outermost ones, the data name one treasure."""
    W = validate_preferences(preferences, dim=2)
    order = np.argsort(W[:, 0])
    w1, chosen = W[order, 0], [targets[i] for i in order]
    allowed = []
    for w in validate_preferences(sweep, dim=2):
        k = int(np.searchsorted(w1, w[0]))  # w1[k - 1] < w[0] <= w1[k]
        if k < len(w1) and np.isclose(w1[k], w[0]):
            allowed.append({chosen[k]})
        elif k == 0 or k == len(w1):
            allowed.append({chosen[min(k, len(w1) - 1)]})
        else:
            allowed.append({chosen[k - 1], chosen[k]})
    return allowed


@dataclass
class DSTExperts:
    """Appendix A.7 experts on Deep Sea Treasure, their sampled demonstrations and what they are scored by."""

    dst: DeepSeaTreasure
    preferences: np.ndarray
    targets: list[tuple[int, int]]
    policies: list[np.ndarray]
    demonstrations: list[list[Trajectory]]
    occupancies: list[np.ndarray]
    returns: np.ndarray  # (n, d) exact expected undiscounted vector returns
    lengths: np.ndarray
    random_returns: np.ndarray  # (d,) the uniform random policy under the same time limit

    def normalized(self, vector_returns: np.ndarray) -> np.ndarray:
        """Normalized scalarized return per agent: 0 = random policy, 1 = its expert (Table 2/5 convention)."""
        W = self.preferences
        score = np.sum(np.asarray(vector_returns) * W, axis=-1)
        return normalized_return(score, W @ self.random_returns, np.sum(self.returns * W, axis=1))


def dst_experts(dst: DeepSeaTreasure, preferences, n_demos: int, rng: np.random.Generator) -> DSTExperts:
    """One expert per preference aiming at its optimal treasure under ``dst.mdp.gamma``, ``n_demos`` episodes each.

    ``n_demos=0`` uses the exact occupancy measures instead of samples.
    """
    mdp = dst.mdp
    W = validate_preferences(preferences, dim=mdp.reward_dim)
    targets = [target_treasure(dst, w) for w in W]
    policies = [expert_policy(dst, t) for t in targets]
    if n_demos:
        demos = [sample_demonstrations(mdp, pi, n_demos, TIME_LIMIT, rng) for pi in policies]
        occupancies = [empirical_occupancy(mdp, d) for d in demos]
    else:
        demos, occupancies = [[] for _ in policies], [decision_occupancy(mdp, pi) for pi in policies]
    stats = [episode_statistics(mdp, pi, TIME_LIMIT) for pi in policies]
    uniform = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    return DSTExperts(
        dst=dst, preferences=W, targets=targets, policies=policies, demonstrations=demos, occupancies=occupancies,
        returns=np.array([s.vector_return for s in stats]), lengths=np.array([s.length for s in stats]),
        random_returns=episode_statistics(mdp, uniform, TIME_LIMIT).vector_return,
    )


def random_policies(mdp: TabularMOMDP, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """n random stochastic policies (Dirichlet rows): the π_i⁰ a seed starts from."""
    return [rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states) for _ in range(n)]
