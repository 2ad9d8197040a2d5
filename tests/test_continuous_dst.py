"""Continuous Deep Sea Treasure and the preference wrapper (Chapter 4)."""

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from moirl_lite.envs import dst as grid
from moirl_lite.envs.continuous_dst import ENV_ID, ContinuousDST, treasure_cell_of
from moirl_lite.envs.preference import PreferenceEnv, make_env, reward_dim

RIGHT, DOWN, LEFT, UP = (np.array(a, np.float32) for a in ([1, 0], [0, 1], [-1, 0], [0, -1]))


def run(env, actions):
    out = []
    for a in actions:
        out.append(env.step(a))
        if out[-1][2] or out[-1][3]:
            break
    return out


def test_passes_gymnasium_env_checker():
    env = make_env(ENV_ID).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # the only complaint allowed is the one every MO env gets: its reward is a vector
    others = [str(w.message) for w in caught if "must be a float" not in str(w.message)]
    assert others == []


def test_registered_with_time_limit_and_vector_reward():
    env = make_env(ENV_ID)
    assert env.spec.max_episode_steps == grid.TIME_LIMIT
    assert reward_dim(env) == 2
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, [0.5, 0.5])
    for t in range(grid.TIME_LIMIT):
        obs, r, terminated, truncated, info = env.step(LEFT)  # into the wall: never reaches a treasure
        np.testing.assert_array_equal(r, [0.0, -1.0])
        np.testing.assert_array_equal(info["vector_reward"], r)
    assert truncated and not terminated


@pytest.mark.parametrize("row,col", grid.TREASURE_CELLS)
def test_every_treasure_in_the_discrete_number_of_steps(row, col):
    """Going right along the surface, then straight down, with steps of length 0.999 (a tanh actor)."""
    env = ContinuousDST()
    env.reset(seed=0)
    s = np.float32(0.999)
    steps = run(env, [RIGHT * s] * col + [DOWN * s] * 30)
    _, r, terminated, _, _ = steps[-1]
    value = grid.sea_map()[row, col]
    assert terminated and r[0] == pytest.approx(value) and len(steps) == row + col
    assert treasure_cell_of(value) == (row, col)


def test_seabed_blocks_and_l1_step():
    env = ContinuousDST()
    env.reset(seed=0)
    obs, *_ = env.step(np.array([1.0, 1.0], np.float32))  # L1 norm 2 → rescaled to (0.5, 0.5)
    np.testing.assert_allclose(obs, [1.0, 1.0])
    env._pos = np.array([3.2, 3.8], np.float32)  # open water, cell (3, 3); cell (4, 2) is seabed
    obs, r, terminated, *_ = env.step(np.array([-0.5, 0.5], np.float32))  # would end at (2.7, 4.3)
    np.testing.assert_allclose(obs, [3.2, 3.8])  # a move ending in the seabed is refused
    assert r[0] == 0.0 and r[1] == -1.0 and not terminated
    obs, *_ = env.step(np.array([20.0, 0.0], np.float32))  # actions are clipped to the box first
    np.testing.assert_allclose(obs, [4.2, 3.8])


def test_exploring_starts_cover_open_water_only():
    env = ContinuousDST()
    cells = {env.cell(env.reset(seed=s, options={"random_start": True})[0]) for s in range(400)}
    assert all(env.grid[c] == 0.0 for c in cells) and len(cells) > 40


def test_preference_wrapper_scalarizes_and_reports_episode():
    env = PreferenceEnv(make_env(ENV_ID), [0.5, 0.5])
    env.reset(seed=0, options={"preference": [0.9, 0.1]})
    steps = run(env, [RIGHT] * 3 + [DOWN * 0.999] * 5)
    _, r, terminated, _, info = steps[-1]
    assert terminated and r == pytest.approx(0.9 * 14.0 - 0.1)
    np.testing.assert_allclose(info["episode"]["vector_return"], [14.0, -7.0])
    assert info["episode"]["scalar_return"] == pytest.approx(0.9 * 14.0 - 0.1 * 7)
    assert info["episode"]["length"] == 7


def test_preference_wrapper_rejects_bad_preferences():
    with pytest.raises(ValueError, match="2 objectives"):
        PreferenceEnv(make_env(ENV_ID), [0.2, 0.3, 0.5])
    env = PreferenceEnv(make_env(ENV_ID), [0.5, 0.5])
    with pytest.raises(ValueError, match="sums to"):
        env.reset(options={"preference": [0.5, 0.6]})


def test_wrapper_works_on_mo_gymnasium_envs():
    env = PreferenceEnv(make_env("deep-sea-treasure-v0"), [0.5, 0.5])
    env.reset(seed=0)
    _, r, terminated, _, info = env.step(1)  # down: the 0.7 treasure
    assert terminated and r == pytest.approx(0.5 * 0.7 - 0.5)
    np.testing.assert_allclose(info["episode"]["vector_return"], [0.7, -1.0])
