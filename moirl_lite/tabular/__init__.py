"""Exact small worlds: finite MOMDPs evaluated and solved by linear algebra (paper §2, §4.1). No torch here.

``admm``, ``irl``, ``demos`` and ``moirl`` are imported by name (``moirl_lite.tabular.moirl``): they load
cvxpy/scipy.optimize, which the foundation chapters do not need.
"""

from .mdp import (
    EpisodeStatistics,
    TabularMOMDP,
    Trajectory,
    absorption_probabilities,
    check_policy,
    deterministic_policy,
    episode_statistics,
    occupancy_measure,
    policy_evaluation,
    random_momdp,
    rollout,
    state_transition,
    vector_return,
)
from .planning import ScalarizedSolution, pareto_front, solve_scalarized
from .soft_rl import (
    SoftSolution,
    boltzmann_policy,
    inverse_soft_bellman,
    soft_bellman,
    soft_policy_evaluation,
    soft_policy_iteration,
    soft_value,
    soft_value_iteration,
)

__all__ = [
    "EpisodeStatistics",
    "ScalarizedSolution",
    "SoftSolution",
    "TabularMOMDP",
    "Trajectory",
    "absorption_probabilities",
    "boltzmann_policy",
    "check_policy",
    "deterministic_policy",
    "episode_statistics",
    "inverse_soft_bellman",
    "occupancy_measure",
    "pareto_front",
    "policy_evaluation",
    "random_momdp",
    "rollout",
    "soft_bellman",
    "soft_policy_evaluation",
    "soft_policy_iteration",
    "soft_value",
    "soft_value_iteration",
    "solve_scalarized",
    "state_transition",
    "vector_return",
]
