"""The demonstration file format: exact round trips and clear errors for bad files (Chapter 4)."""

import numpy as np
import pytest

from moirl_lite.demos import DemoFileError, Demonstrations, collect_demonstrations, concatenate
from moirl_lite.envs.continuous_dst import ENV_ID


def policy(obs, pref):  # right along the surface when ω favours treasure, else straight down
    return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)


@pytest.fixture(scope="module")
def demos():
    a = collect_demonstrations(policy, ENV_ID, [0.9, 0.1], episodes=3, seed=0)
    b = collect_demonstrations(policy, ENV_ID, [0.1, 0.9], episodes=2, seed=5, annotated=False)
    return concatenate(a, b)


def test_collected_trajectories_are_consistent(demos):
    assert demos.n_episodes == 5 and demos.lengths.sum() == len(demos.obs)
    starts = demos.starts
    np.testing.assert_allclose(demos.obs[starts], [[0.5, 0.5]] * 5)
    ends = starts + demos.lengths - 1
    assert demos.terminated[ends].all() and demos.terminated.sum() == 5
    inner = np.setdiff1d(np.arange(len(demos.obs)), ends)
    np.testing.assert_array_equal(demos.next_obs[inner], demos.obs[inner + 1])
    R = demos.vector_returns()
    np.testing.assert_allclose(R[:, 1], -demos.lengths)
    np.testing.assert_array_equal(demos.annotated, [True] * 3 + [False] * 2)
    np.testing.assert_array_equal(demos.preference_index([[0.9, 0.1], [0.1, 0.9]]), [0, 0, 0, 1, 1])


def test_an_episode_that_ends_on_the_time_limit_is_terminated(monkeypatch):
    # gymnasium's TimeLimit reports truncated too when the last allowed step is terminal (a Mo-Walker fall at
    # step 1 000 did): the step is recorded as terminated only, and the set is valid
    from moirl_lite.envs import preference

    length = collect_demonstrations(policy, ENV_ID, [0.9, 0.1], episodes=1).lengths[0]
    make = preference.make_env
    monkeypatch.setattr(preference, "make_env", lambda env_id: make(env_id, max_episode_steps=int(length)))
    cut = collect_demonstrations(policy, ENV_ID, [0.9, 0.1], episodes=1)
    assert cut.lengths.tolist() == [length]
    assert cut.terminated[-1] and not cut.truncated.any()


def test_fell_is_whether_each_trajectory_terminated(demos, monkeypatch):
    assert demos.fell().tolist() == [True] * 5  # every DST episode ends at a treasure
    from moirl_lite.envs import preference

    make = preference.make_env
    monkeypatch.setattr(preference, "make_env", lambda env_id: make(env_id, max_episode_steps=3))
    cut = collect_demonstrations(policy, ENV_ID, [0.9, 0.1], episodes=2)
    assert cut.lengths.tolist() == [3, 3] and cut.fell().tolist() == [False, False]
    assert concatenate(cut, demos).fell().tolist() == [False, False] + [True] * 5


def test_round_trip_is_exact(demos, tmp_path):
    path = demos.save(tmp_path / "d.npz")
    back = Demonstrations.load(path, env_id=ENV_ID, reward_dim=2, obs_dim=2, act_dim=2)
    assert back.env_id == demos.env_id
    for name in ("obs", "act", "reward", "next_obs", "terminated", "truncated", "lengths", "preference",
                 "label", "annotated"):
        a, b = getattr(demos, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def test_select_keeps_whole_trajectories(demos):
    sub = demos.select([4, 0])
    assert sub.n_episodes == 2
    np.testing.assert_array_equal(sub.lengths, demos.lengths[[4, 0]])
    np.testing.assert_allclose(sub.vector_returns(), demos.vector_returns()[[4, 0]])


def _write(tmp_path, demos, **changes):
    arrays = {k: getattr(demos, k) for k in ("obs", "act", "reward", "next_obs", "terminated", "truncated",
                                             "lengths", "preference", "label", "annotated")}
    arrays.update(format=np.int64(1), env_id=np.str_(demos.env_id))
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("changes,message", [
    ({"reward": None}, "missing reward"),
    ({"lengths": np.array([1, 2, 3, 4, 5])}, "sum to"),
    ({"act": np.zeros((3, 2), np.float32)}, "act has shape"),
    ({"obs": None, "next_obs": None}, "missing next_obs, obs"),
    ({"label": np.tile([0.5, 0.6], (5, 1))}, "label: Preference"),
    ({"preference": np.tile([1 / 3] * 3, (5, 1))}, r"preference has shape \(5, 3\)"),
    ({"reward": np.zeros((1, 2), np.float64)}, "reward has dtype float64"),
    ({"format": np.int64(7)}, "format version 7"),
])
def test_bad_files_are_named(demos, tmp_path, changes, message):
    with pytest.raises(DemoFileError, match=message):
        Demonstrations.load(_write(tmp_path, demos, **changes))


def test_mismatch_with_caller_and_corrupt_bytes(demos, tmp_path):
    path = demos.save(tmp_path / "d.npz")
    with pytest.raises(DemoFileError, match="not 'mo-hopper-v5'"):
        Demonstrations.load(path, env_id="mo-hopper-v5")
    with pytest.raises(DemoFileError, match="reward dimension is 2, expected 3"):
        Demonstrations.load(path, reward_dim=3)
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DemoFileError, match="not a readable"):
        Demonstrations.load(tmp_path / "cut.npz")
    with pytest.raises(DemoFileError, match="no such"):
        Demonstrations.load(tmp_path / "absent.npz")


def test_pickled_objects_are_refused(demos, tmp_path):
    path = _write(tmp_path, demos, label=np.array([{"a": 1}] * 5, dtype=object))
    with pytest.raises(DemoFileError, match="not a readable"):
        Demonstrations.load(path)


def test_nan_in_demos_is_refused(demos):
    with pytest.raises(DemoFileError, match="NaN"):
        Demonstrations(env_id=ENV_ID, obs=np.full_like(demos.obs, np.nan), act=demos.act, reward=demos.reward,
                       next_obs=demos.next_obs, terminated=demos.terminated, truncated=demos.truncated,
                       lengths=demos.lengths, preference=demos.preference, label=demos.label,
                       annotated=demos.annotated)


# ----------------------------------------------------------------------------------------------------------
# Fuzzing the loader: whatever the bytes, the outcome is a valid Demonstrations or a DemoFileError

import io  # noqa: E402
import tempfile  # noqa: E402

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from moirl_lite.demos import DemoFileError  # noqa: E402

_FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _real_file() -> bytes:
    def scripted(obs, pref):
        return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)

    from moirl_lite.demos import collect_demonstrations
    from moirl_lite.envs.continuous_dst import ENV_ID

    with tempfile.TemporaryDirectory() as d:
        collect_demonstrations(scripted, ENV_ID, [0.5, 0.5], episodes=2).save(f"{d}/d.npz")
        return open(f"{d}/d.npz", "rb").read()


REAL = _real_file()
with np.load(io.BytesIO(REAL), allow_pickle=False) as _data:
    REAL_ARRAYS = {k: _data[k] for k in _data.files}


def _load_bytes(data: bytes):
    with tempfile.TemporaryDirectory() as d:
        path = f"{d}/f.npz"
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            demos = Demonstrations.load(path)
        except DemoFileError:
            return None
    demos.validate()  # what loads is valid
    return demos


@_FUZZ
@given(st.binary(max_size=3000))
def test_random_bytes_load_or_raise_a_demo_file_error(data):
    _load_bytes(data)


@_FUZZ
@given(st.integers(0, len(REAL)), st.binary(max_size=64))
def test_truncated_and_corrupted_real_files_load_or_raise_a_demo_file_error(cut, junk):
    _load_bytes(REAL[:cut])
    _load_bytes(REAL[:cut] + junk + REAL[cut + len(junk):])


_ARRAYS = st.one_of(
    st.integers(-3, 5).map(np.int64), st.booleans().map(np.bool_), st.text(max_size=5).map(np.str_),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=12).map(lambda v: np.array(v, np.float32)),
    st.lists(st.integers(-2, 200), max_size=6).map(lambda v: np.array(v, np.int64)),
    st.lists(st.booleans(), max_size=40).map(lambda v: np.array(v, np.bool_)),
    st.lists(st.floats(-2, 2), min_size=0, max_size=12).map(lambda v: np.array(v, np.float64).reshape(-1, 2)
                                                            if len(v) % 2 == 0 else np.array(v)),
)


@_FUZZ
@given(st.sampled_from(sorted(REAL_ARRAYS)), _ARRAYS, st.booleans())
def test_mutated_arrays_load_or_raise_a_demo_file_error(key, value, drop):
    arrays = dict(REAL_ARRAYS)
    if drop:
        del arrays[key]
    else:
        arrays[key] = value
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _load_bytes(buf.getvalue())
