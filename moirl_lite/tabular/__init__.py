"""Exact small worlds: finite MOMDPs evaluated and solved by linear algebra (paper §2, §4.1). No torch here."""

from .mdp import (
    TabularMOMDP,
    Trajectory,
    check_policy,
    deterministic_policy,
    occupancy_measure,
    policy_evaluation,
    rollout,
    state_transition,
    vector_return,
)
from .planning import ScalarizedSolution, pareto_front, solve_scalarized

__all__ = [
    "TabularMOMDP",
    "Trajectory",
    "ScalarizedSolution",
    "check_policy",
    "deterministic_policy",
    "occupancy_measure",
    "pareto_front",
    "policy_evaluation",
    "rollout",
    "solve_scalarized",
    "state_transition",
    "vector_return",
]
