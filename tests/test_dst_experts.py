"""The paper's stochastic DST experts (Appendix A.7): they end on their own target, by a shortest path."""

import numpy as np
import pytest

from moirl_lite.envs import TREASURE_CELLS, expert_policy, make_dst, target_treasure
from moirl_lite.tabular import absorption_probabilities, pareto_front, rollout, vector_return

PAPER_PREFERENCES = {(0.9, 0.1): (10, 9), (0.5, 0.5): (4, 3), (0.1, 0.9): (1, 0)}  # at gamma = 0.99


@pytest.mark.parametrize("omega, cell", PAPER_PREFERENCES.items())
def test_targets_of_the_papers_preferences_at_gamma_099(omega, cell):
    assert target_treasure(make_dst(gamma=0.99), omega) == cell


@pytest.mark.parametrize("target", TREASURE_CELLS)
def test_expert_only_ever_ends_on_its_target_by_a_shortest_path(target):
    dst = make_dst(gamma=0.99)
    pi = expert_policy(dst, target)
    ends = absorption_probabilities(dst.mdp, pi)
    assert ends[dst.state(*target)] == pytest.approx(1.0, abs=1e-12)
    # every path is a shortest one, so the expected discounted return is the front's point for this treasure
    front = pareto_front(dst.mdp, horizon=100)
    np.testing.assert_allclose(vector_return(dst.mdp, pi), front[TREASURE_CELLS.index(target)], atol=1e-9)


def test_expert_is_stochastic_where_it_has_a_choice():
    dst = make_dst(gamma=0.99)
    pi = expert_policy(dst, (10, 9))
    rng = np.random.default_rng(0)
    paths = {tuple(rollout(dst.mdp, pi, horizon=100, rng=rng).states) for _ in range(50)}
    assert len(paths) > 10
    assert all(len(p) == 20 and p[-1] == dst.state(10, 9) for p in paths)


def test_the_naive_border_lets_the_expert_stumble_onto_a_nearer_treasure():
    dst = make_dst(gamma=0.99)
    naive = expert_policy(dst, (10, 9), other_treasures_are_border=False)
    ends = absorption_probabilities(dst.mdp, naive)
    assert ends[dst.state(10, 9)] < 0.99


def test_expert_rejects_a_cell_without_treasure():
    with pytest.raises(ValueError, match="no treasure"):
        expert_policy(make_dst(), (0, 5))
