"""Demonstrations, soft policy iteration, exact episode statistics and the MOIRL rounds of Chapter 3."""

import numpy as np
import pytest

from moirl_lite.envs import expert_policy, make_dst
from moirl_lite.tabular import random_momdp, soft_value_iteration
from moirl_lite.tabular.demos import decision_occupancy, empirical_occupancy, sample_demonstrations
from moirl_lite.tabular.mdp import episode_statistics
from moirl_lite.tabular.moirl import (MOIRLConfig, dst_experts, identifiable_targets, moirl, random_policies,
                                     transfer)
from moirl_lite.tabular.soft_rl import soft_policy_iteration

PAPER_PREFERENCES = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("alpha", [0.05, 1.0])
def test_soft_policy_iteration_equals_value_iteration(seed, alpha):
    mdp = random_momdp(seed, n_states=8, n_actions=3, reward_dim=1, gamma=0.95, n_terminal=2)
    r = mdp.R[:, :, 0]
    a, b = soft_policy_iteration(mdp, r, alpha), soft_value_iteration(mdp, r, alpha, tol=1e-13)
    np.testing.assert_allclose(a.Q, b.Q, atol=1e-8)
    assert a.iterations < 50


def test_empirical_occupancy_converges_to_the_exact_one():
    dst = make_dst("convex", 0.99)
    pi = expert_policy(dst, (4, 3))
    exact = decision_occupancy(dst.mdp, pi)
    demos = sample_demonstrations(dst.mdp, pi, 4000, 100, np.random.default_rng(0))
    assert np.abs(empirical_occupancy(dst.mdp, demos) - exact).sum() < 0.01
    assert exact.sum() == pytest.approx(1 - 0.99**7)  # every episode lasts 7 steps
    one = sample_demonstrations(dst.mdp, expert_policy(dst, (1, 0)), 1, 100, np.random.default_rng(0))
    np.testing.assert_allclose(empirical_occupancy(dst.mdp, one), decision_occupancy(dst.mdp, expert_policy(dst, (1, 0))))


def test_bad_demonstrations_are_refused():
    dst = make_dst()
    demos = sample_demonstrations(dst.mdp, expert_policy(dst, (1, 0)), 2, 100, np.random.default_rng(0))
    small = random_momdp(0, n_states=4, n_actions=4)
    with pytest.raises(ValueError, match="leaves"):
        empirical_occupancy(small, demos)
    with pytest.raises(ValueError, match="No trajectories"):
        empirical_occupancy(dst.mdp, [])
    with pytest.raises(ValueError, match="at least one"):
        sample_demonstrations(dst.mdp, expert_policy(dst, (1, 0)), 0, 100, np.random.default_rng(0))


def test_episode_statistics_are_exact():
    dst = make_dst("convex", 0.99)
    stats = episode_statistics(dst.mdp, expert_policy(dst, (10, 9)), 100)
    np.testing.assert_allclose(stats.vector_return, [23.7, -19.0])
    assert stats.length == pytest.approx(19.0)
    assert stats.end_state[dst.state(10, 9)] == pytest.approx(1.0)
    cut = episode_statistics(dst.mdp, expert_policy(dst, (10, 9)), 5)  # the time limit cuts it off
    assert cut.length == pytest.approx(5.0) and cut.vector_return[0] == 0.0


@pytest.mark.parametrize("seed", range(5))
def test_moirl_reaches_every_expert_within_ten_rounds(seed):
    dst = make_dst("convex", 0.99)
    rng = np.random.default_rng(seed)
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=10, rng=rng)
    result = moirl(dst.mdp, PAPER_PREFERENCES, experts.occupancies, MOIRLConfig(rounds=10),
                   random_policies(dst.mdp, 3, rng))
    last = result.history[-1]
    assert np.all(experts.normalized(last.vector_returns) >= 0.99)
    np.testing.assert_allclose(last.lengths, experts.lengths)
    assert [dst.cell(s) for s in last.end_states] == experts.targets
    first = result.history[0]
    assert np.any(experts.normalized(first.vector_returns) < 0.99)  # it is learned, not given
    # the soft policies the agents train are scored too, exactly, and they wander: below the greedy reading
    soft = episode_statistics(dst.mdp, result.policies[0], MOIRLConfig().horizon)
    np.testing.assert_allclose(last.soft_vector_returns[0], soft.vector_return)
    assert result.lengths("soft")[-1][0] == pytest.approx(soft.length)
    assert np.all(result.scalarized_returns("soft")[-1] < result.scalarized_returns("greedy")[-1])
    with pytest.raises(ValueError, match="greedy' or 'soft"):
        result.scalarized_returns("mean")


def test_plain_linear_objective_oscillates():
    dst = make_dst("convex", 0.99)
    rng = np.random.default_rng(0)
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=10, rng=rng)
    config = MOIRLConfig(rounds=10, step=None, penalty=1.0, admm_iters=500)
    result = moirl(dst.mdp, PAPER_PREFERENCES, experts.occupancies, config, random_policies(dst.mdp, 3, rng))
    scores = np.array([experts.normalized(rec.vector_returns).min() for rec in result.history])
    assert np.all(scores[-5:] < 0.99)
    assert np.isclose(np.abs(result.reward), 1.0).mean() > 0.75  # most reward entries sit on a bound of the box
    moves = [rec.reward_change for rec in result.history[1:]]
    assert min(moves) > 1.0  # and the reward keeps jumping from round to round


def test_cvxpy_and_closed_form_give_the_same_rounds():
    dst = make_dst("convex", 0.99)
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=0, rng=np.random.default_rng(0))
    runs = [moirl(dst.mdp, PAPER_PREFERENCES, experts.occupancies, MOIRLConfig(rounds=2, admm_iters=3, method=m))
            for m in ("closed_form", "cvxpy")]
    np.testing.assert_allclose(runs[0].reward, runs[1].reward, atol=1e-5)


def test_transfer_reports_where_each_preference_ends():
    dst = make_dst("convex", 0.99)
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=0, rng=np.random.default_rng(0))
    result = moirl(dst.mdp, PAPER_PREFERENCES, experts.occupancies, MOIRLConfig(rounds=10))
    outcomes = transfer(dst.mdp, result.reward, PAPER_PREFERENCES, alpha=0.4)
    assert [dst.cell(o.end_state) for o in outcomes] == experts.targets


def test_moirl_refuses_mismatched_inputs():
    dst = make_dst()
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="one"):
        moirl(dst.mdp, PAPER_PREFERENCES, experts.occupancies[:2])
    with pytest.raises(ValueError, match="simplex|sum"):
        moirl(dst.mdp, [[0.9, 0.2]] * 3, experts.occupancies)
    with pytest.raises(ValueError):
        MOIRLConfig(alpha=0.0)


def test_identifiable_targets_bracket_the_choice_between_demonstrated_preferences():
    prefs = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
    allowed = identifiable_targets(prefs, ["far", "mid", "near"], [[0.95, 0.05], [0.9, 0.1], [0.7, 0.3],
                                                                  [0.5, 0.5], [0.3, 0.7], [0.05, 0.95]])
    assert allowed == [{"far"}, {"far"}, {"far", "mid"}, {"mid"}, {"mid", "near"}, {"near"}]
    with pytest.raises(ValueError):
        identifiable_targets([[0.5, 0.3, 0.2]], ["x"], [[0.5, 0.5]])


@pytest.mark.parametrize("init, given", [(-1.0, [False, False, True]), (-0.5, [False, False, False])])
def test_initial_reward_decides_whether_a_target_is_given_before_any_demonstration(init, given):
    # Chapter 3: with alpha = 0.4 the entropy bonus is worth up to 0.4 ln 4 = 0.55 a step. A step cost of 1
    # sends every agent to the nearest treasure (the [0.1, 0.9] expert's own); a cost of 0.5 sends none.
    dst = make_dst("convex", 0.99)
    experts = dst_experts(dst, PAPER_PREFERENCES, n_demos=0, rng=np.random.default_rng(0))
    config = MOIRLConfig(init_reward=init)
    r0 = np.full((dst.mdp.n_states, dst.mdp.n_actions, 2), config.init_reward)
    ends = [o.end_state for o in transfer(dst.mdp, r0, PAPER_PREFERENCES, alpha=config.alpha)]
    assert [dst.cell(e) == t for e, t in zip(ends, experts.targets)] == given
