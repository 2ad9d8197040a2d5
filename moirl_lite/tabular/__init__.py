"""Exact small worlds: finite MOMDPs evaluated and solved by linear algebra (paper §2, §4.1). No torch here."""

from .mdp import (
    TabularMOMDP,
    Trajectory,
    absorption_probabilities,
    check_policy,
    deterministic_policy,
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
    soft_value,
    soft_value_iteration,
)

__all__ = [
    "ScalarizedSolution",
    "SoftSolution",
    "TabularMOMDP",
    "Trajectory",
    "absorption_probabilities",
    "boltzmann_policy",
    "check_policy",
    "deterministic_policy",
    "inverse_soft_bellman",
    "occupancy_measure",
    "pareto_front",
    "policy_evaluation",
    "random_momdp",
    "rollout",
    "soft_bellman",
    "soft_policy_evaluation",
    "soft_value",
    "soft_value_iteration",
    "solve_scalarized",
    "state_transition",
    "vector_return",
]
