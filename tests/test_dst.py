"""Deep Sea Treasure: our tables against MO-Gymnasium, the Pareto front and the ambiguity interval."""

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest

from moirl_lite.envs import TIME_LIMIT, make_dst, target_treasure
from moirl_lite.metrics import convex_coverage_set, optimality_interval, pareto_filter
from moirl_lite.tabular import pareto_front

MAPS = ["convex", "concave"]


def reachable_states(dst) -> set[int]:
    nxt = dst.mdp.next_state()
    seen, frontier = {dst.start}, [dst.start]
    while frontier:
        s = frontier.pop()
        if dst.mdp.terminal[s]:
            continue
        for s2 in nxt[s]:
            if int(s2) not in seen:
                seen.add(int(s2))
                frontier.append(int(s2))
    return seen


@pytest.mark.parametrize("map_name", MAPS)
def test_tables_step_exactly_like_mo_gymnasium(map_name):
    dst = make_dst(map_name)
    env = mo_gym.make(dst.gym_id)
    reachable = reachable_states(dst)
    assert len(reachable) == dst.mdp.n_states  # every non-seabed cell is reachable
    nxt = dst.mdp.next_state()
    checked = 0
    for s in sorted(reachable):
        if dst.mdp.terminal[s]:
            continue
        for a in range(dst.mdp.n_actions):
            env.reset(seed=0)
            env.unwrapped.current_state = np.array(dst.cell(s), dtype=np.int32)
            obs, reward, terminated, truncated, _ = env.step(a)
            assert tuple(obs) == dst.cell(int(nxt[s, a])), (s, a)
            np.testing.assert_array_equal(reward, dst.mdp.R[s, a].astype(np.float32))
            assert terminated == bool(dst.mdp.terminal[nxt[s, a]])
            assert not truncated
            checked += 1
    assert checked == 4 * (dst.mdp.n_states - 10)
    env.close()


@pytest.mark.parametrize("map_name", MAPS)
def test_start_state_and_time_limit_match(map_name):
    dst = make_dst(map_name)
    env = mo_gym.make(dst.gym_id)
    obs, _ = env.reset(seed=0)
    assert tuple(obs) == dst.cell(dst.start)
    assert env.spec.max_episode_steps == TIME_LIMIT
    env.close()


@pytest.mark.parametrize("map_name", MAPS)
@pytest.mark.parametrize("gamma", [1.0, 0.99, 0.9])
def test_pareto_front_matches_mo_gymnasium(map_name, gamma):
    dst = make_dst(map_name, gamma=gamma)
    ours = pareto_front(dst.mdp, horizon=TIME_LIMIT)
    # MO-Gymnasium discounts the 10 undiscounted points without re-filtering; at γ = 0.9 one of them
    # becomes dominated, so we compare with its non-dominated subset.
    theirs = pareto_filter(gym.make(dst.gym_id).unwrapped.pareto_front(gamma=gamma))
    assert len(ours) == (10 if gamma >= 0.99 else len(theirs))
    np.testing.assert_allclose(ours, theirs[np.argsort(theirs[:, 0])], atol=1e-6)


def test_undiscounted_front_is_treasure_against_steps():
    dst = make_dst("convex", gamma=1.0)
    front = pareto_front(dst.mdp, horizon=TIME_LIMIT)
    np.testing.assert_allclose(front[:, 0], dst.treasure_values)
    steps = [r + c for r, c in ((1, 0), (2, 1), (3, 2), (4, 3), (4, 4), (4, 5), (7, 6), (7, 7), (9, 8), (10, 9))]
    np.testing.assert_allclose(front[:, 1], -np.array(steps))


def test_convex_map_is_convex_and_concave_map_is_not():
    convex = pareto_front(make_dst("convex", gamma=1.0).mdp, horizon=TIME_LIMIT)
    concave = pareto_front(make_dst("concave", gamma=1.0).mdp, horizon=TIME_LIMIT)
    assert len(convex_coverage_set(convex)) == 10
    assert len(convex_coverage_set(concave)) < 10


def ending_treasure(dst, omega) -> float:
    return dst.treasure(dst.state(*target_treasure(dst, omega)))


def test_ambiguity_interval_of_the_farthest_treasure():
    """Paper §3: the farthest treasure is optimal from about [0.607, 0.393] to [1, 0]; exactly 20/33."""
    dst = make_dst("convex", gamma=1.0)
    front = pareto_front(dst.mdp, horizon=TIME_LIMIT)
    lo, hi = optimality_interval(front, int(np.argmax(front[:, 0])))
    assert np.isclose(lo, 20 / 33) and hi == 1.0
    assert abs(lo - 0.607) < 1e-3
    # and the MDP itself agrees on either side of the boundary
    assert ending_treasure(dst, [lo + 1e-3, 1 - lo - 1e-3]) == 23.7
    assert ending_treasure(dst, [lo - 1e-3, 1 - lo + 1e-3]) == 22.4


def test_state_mapping_round_trips_and_rejects_seabed():
    dst = make_dst()
    for s in range(dst.mdp.n_states):
        assert dst.state(*dst.cell(s)) == s
    with pytest.raises(ValueError, match="not a state"):
        dst.state(10, 0)
    with pytest.raises(ValueError, match="Unknown"):
        make_dst("mirrored")
