"""The paper's MuJoCo tasks (Appendix A.2): reward vectors against their documented formulas,
computed from the simulator's own state on recorded steps, healthy reward and termination."""

import numpy as np
import pytest

from moirl_lite.config import project_root
from moirl_lite.envs import LOCOMOTION, MO_ANT, MO_HUMANOID, MO_WALKER, PreferenceEnv, make_env

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _actions(env, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(env.action_space.low, env.action_space.high, size=(n, env.action_space.shape[0]))


def _recorded_steps(env_id, position, n=60, seed=0):
    """(vector reward, action, Δposition/dt, healthy after the step, terminated) for ``n`` random steps."""
    env = make_env(env_id)
    env.reset(seed=seed)
    u = env.unwrapped
    rows = []
    for a in _actions(env, n, seed):
        before = position(u).copy()
        _, r, terminated, truncated, _ = env.step(a)
        velocity = (position(u) - before) / u.dt
        rows.append((np.asarray(r, dtype=float), a, velocity, float(getattr(u, "is_healthy", 0.0)), terminated))
        if terminated or truncated:
            break
    env.close()
    return rows


@pytest.mark.parametrize("name, obs_dim, act_dim, reward_dim", [
    ("halfcheetah", 17, 6, 2), ("walker", 17, 6, 2), ("ant", 27, 8, 2), ("hopper", 11, 3, 3), ("humanoid", 348, 17, 5)])
def test_spaces_and_time_limit(name, obs_dim, act_dim, reward_dim):
    env_id, objectives, preferences = LOCOMOTION[name]
    env = make_env(env_id)
    assert env.observation_space.shape == (obs_dim,)
    assert env.action_space.shape == (act_dim,)
    assert env.unwrapped.reward_space.shape == (reward_dim,) == (len(objectives),)
    assert env.spec.max_episode_steps == 1000
    assert np.allclose(np.sum(preferences, axis=1), 1) and np.shape(preferences)[1] == reward_dim
    env.close()


def test_halfcheetah_is_velocity_and_unweighted_control_cost():
    for r, a, v, _, terminated in _recorded_steps("mo-halfcheetah-v5", lambda u: u.data.qpos[:1]):
        assert np.allclose(r, [v[0], -np.sum(a**2)], atol=1e-4)
        assert not terminated  # HalfCheetah never falls


def test_walker_adds_the_healthy_reward_to_both_objectives():
    rows = _recorded_steps(MO_WALKER, lambda u: u.data.qpos[:1], n=300)
    for r, a, v, healthy, _ in rows:
        assert np.allclose(r, np.array([v[0], -np.sum(a**2)]) + healthy, atol=1e-4)
    assert rows[-1][4] and rows[-1][3] == 0.0  # random actions fall within 300 steps: no healthy reward then


def test_walker_equals_mo_gymnasiums_walker():
    ours, theirs = make_env(MO_WALKER), make_env("mo-walker2d-v5")
    ours.reset(seed=3)
    theirs.reset(seed=3)
    for a in _actions(ours, 50, 3):
        o1, r1, t1, *_ = ours.step(a)
        o2, r2, t2, *_ = theirs.step(a)
        assert np.allclose(o1, o2) and np.allclose(r1, r2, atol=1e-5) and t1 == t2
        if t1:
            break


def test_ant_has_two_objectives_no_contact_cost_and_27_dim_observation():
    for r, a, v, healthy, _ in _recorded_steps(MO_ANT, lambda u: u.data.body("torso").xpos[:1]):
        assert np.allclose(r, np.array([v[0], -np.sum(a**2)]) + healthy, atol=1e-4)


def test_hopper_objectives_are_velocity_height_control_plus_healthy():
    env = make_env("mo-hopper-v5")
    env.reset(seed=0)
    u = env.unwrapped
    z0 = u.init_qpos[1]
    for a in _actions(env, 100):
        x = u.data.qpos[0]
        _, r, terminated, *_ = env.step(a)
        healthy = float(u.is_healthy)
        expected = np.array([(u.data.qpos[0] - x) / u.dt, 10 * (u.data.qpos[1] - z0), -np.sum(a**2)]) + healthy
        assert np.allclose(r, expected, atol=1e-4)
        if terminated:
            assert healthy == 0.0
            break


def test_humanoid_five_objectives_with_elbow_angles():
    def mass_centre(u):
        mass = u.model.body_mass[:, None]
        return (mass * u.data.xipos).sum(0)[:2] / mass.sum()

    env = make_env(MO_HUMANOID)
    env.reset(seed=0)
    u = env.unwrapped
    for a in _actions(env, 30):
        before = mass_centre(u).copy()
        _, r, terminated, *_ = env.step(a)
        v = (mass_centre(u) - before) / u.dt
        left, right = u.data.joint("left_elbow").qpos[0], u.data.joint("right_elbow").qpos[0]
        expected = np.array([v[0], v[1], left, right, -np.sum(a**2)]) + float(u.is_healthy)
        assert np.allclose(r, expected, atol=1e-4)
        if terminated:
            break
    assert u._healthy_reward == 1.0  # the paper's +1, not gymnasium's 5


@pytest.mark.parametrize("env_id", [MO_WALKER, MO_ANT, MO_HUMANOID, "mo-hopper-v5"])
def test_falling_terminates_and_pays_no_healthy_reward(env_id):
    env = make_env(env_id)
    env.reset(seed=0)
    u = env.unwrapped
    still = np.zeros(env.action_space.shape)  # a zero action costs nothing: the control objective is the healthy term
    _, r, terminated, *_ = env.step(still)
    assert not terminated and r[-1] == pytest.approx(1.0)
    qpos = u.data.qpos.copy()
    height, unhealthy = {MO_WALKER: (1, 0.3), "mo-hopper-v5": (1, 0.3), MO_HUMANOID: (2, 0.5), MO_ANT: (2, 1.5)}[env_id]
    qpos[height] = unhealthy  # torso outside its healthy height range (the Ant's also ends when it jumps above 1)
    u.set_state(qpos, u.data.qvel.copy())
    _, r, terminated, truncated, info = env.step(still)
    assert terminated and not truncated
    assert info["reward_survive"] == 0.0 and r[-1] == pytest.approx(0.0)


def test_preference_env_scalarizes_locomotion_rewards():
    env = PreferenceEnv(make_env("mo-hopper-v5"), [0.8, 0.1, 0.1])
    env.reset(seed=0)
    _, scalar, *_, info = env.step(np.zeros(3))
    assert scalar == pytest.approx(float(np.dot([0.8, 0.1, 0.1], info["vector_reward"])))
    with pytest.raises(ValueError):
        env.reset(options={"preference": [0.5, 0.5]})  # Hopper has three objectives


def test_record_frames_and_gif_round_trip(tmp_path):
    import imageio.v2 as imageio

    from moirl_lite.evaluate import random_policy, record_frames
    from moirl_lite.plotting import frame_strip, save_gif

    env = make_env("mo-halfcheetah-v5")
    frames, total = record_frames(random_policy(env.action_space), "mo-halfcheetah-v5", [0.9, 0.1],
                                  steps=8, every=4, size=(64, 48))
    assert frames.shape == (3, 48, 64, 3) and frames.dtype == np.uint8 and frames.std() > 0  # a picture, not blank
    assert total.shape == (2,) and total[1] < 0  # 8 random steps pay control cost
    save_gif(frames, tmp_path / "gait.gif")
    back = imageio.mimread(tmp_path / "gait.gif")
    assert len(back) == 3 and back[0].shape[:2] == (48, 64)
    fig = frame_strip({"ω = [0.9, 0.1]": frames, "again": frames}, n=3)
    assert len(fig.axes) == 6


def test_every_locomotion_task_with_a_sweep_has_a_dominated_hv_reference():
    from moirl_lite.experiment import HV_REFERENCE
    from moirl_lite.preferences import sweep_for

    for name in ("halfcheetah", "walker", "ant", "hopper"):
        env_id, objectives, _ = LOCOMOTION[name]
        ref = HV_REFERENCE[env_id]
        assert len(ref) == len(objectives) and sweep_for(len(ref)).shape[1] == len(ref)
        # a 1 000-step episode can pay at most act_dim of control cost per step
        act_dim = make_env(env_id).action_space.shape[0]
        assert ref[-1] <= -act_dim * 1000 + 1e-9


def test_mujoco_warnings_become_python_warnings_except_gymnasiums_deprecated_attribute():
    import warnings

    from moirl_lite.envs.mujoco import _mujoco_warning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _mujoco_warning("compiler attribute 'settotalmass' is deprecated")
        _mujoco_warning("Nan, Inf or huge value in QACC at DOF 0. The simulation is unstable.")
    assert len(caught) == 1 and "QACC" in str(caught[0].message)


SHIPPED = [name for name in LOCOMOTION if (project_root() / f"data/mujoco/{name}/demos.npz").exists()]
REPLAYS = sorted((project_root() / "results/mujoco").glob("*/replay/*.json"))


def _replay(task: str, network: str) -> dict:
    from moirl_lite.provenance import read_results

    return read_results(project_root() / f"results/mujoco/{task}/replay/{network}.json")["results"]["replay"]


def test_every_shipped_network_has_a_replay_record():
    from moirl_lite.provenance import read_results

    networks = sorted(str(p.relative_to(project_root())) for p in (project_root() / "data/mujoco").glob("*/*.pt"))
    recorded = sorted(read_results(p)["provenance"]["config"]["actor"] for p in REPLAYS)
    assert networks and networks == recorded


@pytest.mark.parametrize("path", REPLAYS, ids=lambda p: f"{p.parent.parent.name}/{p.stem}")
def test_shipped_networks_replay_their_records(path, one_torch_thread):
    """Each shipped network is the one its replay record names (weights digest) and plays its episodes again:
    exactly where this process computes the recorded actions, within Z_TOLERANCE standard errors elsewhere."""
    from moirl_lite.nets import load_actor
    from moirl_lite.provenance import read_results
    from moirl_lite.replay import check_replay

    run = read_results(path)
    actor, meta = load_actor(project_root() / run["provenance"]["config"]["actor"])
    record = run["results"]["replay"]
    assert meta["env_id"] == record["env_id"] and np.allclose(meta["preferences"], record["preferences"])
    check = check_replay(actor, record)
    assert check["ok"], f"{path.name}, {check['path']} path: " + "; ".join(check["problems"])


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_demonstrations_agree_with_their_experts_replays(name):
    """data/mujoco/<task>/demos.npz: 10 labelled demonstrations per training preference, made by each expert's
    mean action from reset seeds 1000 i + k (collect --deterministic --seed 0) on the machine that trained it.
    The expert's replay record plays the same seeds; both are stored, so this holds on every machine."""
    from moirl_lite.demos import Demonstrations
    from moirl_lite.replay import compare_statistically

    env_id, _, prefs = LOCOMOTION[name]
    demos = Demonstrations.load(project_root() / f"data/mujoco/{name}/demos.npz", env_id=env_id)
    R = demos.vector_returns()
    for i, w in enumerate(prefs):
        mine = np.flatnonzero(np.all(np.isclose(demos.preference, w), axis=1))
        assert len(mine) == 10 and np.allclose(demos.label[mine], w) and demos.annotated[mine].all()
        record = _replay(name, f"expert_{i}")
        assert record["seed"] == 1000 * i and record["episodes"] == 10 and np.allclose(record["preferences"], [w])
        (row,) = compare_statistically({"preferences": [w], "vector_returns": [R[mine]]}, record)
        assert row["ok"], f"expert {i}: demonstrations {row['recorded']:.0f}, replays {row['now']:.0f}"


LEARNERS = sorted(p.relative_to(project_root() / "data/mujoco")
                  for p in (project_root() / "data/mujoco").glob("*/moiq_*.pt"))


@pytest.mark.parametrize("network", LEARNERS, ids=str)
def test_shipped_learner_records_agree_with_their_training_results(network):
    """data/mujoco/<task>/moiq_*.pt is the --actor-out of results/mujoco/<task>/<same name>.json; that run's
    held-out test (10 episodes per preference from TEST_SEED, on the machine that trained it; Table 5 reads it)
    agrees with the network's replay record of the same episodes."""
    from moirl_lite.experiment import TEST_SEED, read_runs
    from moirl_lite.replay import compare_to_means

    (run,) = read_runs(f"mujoco/{network.with_suffix('.json')}")
    command = run["provenance"]["command"]
    assert command[command.index("--actor-out") + 1] == f"data/mujoco/{network}"
    test, record = run["results"]["test"], _replay(network.parent.name, network.stem)
    assert record["seed"] == TEST_SEED and record["episodes"] == test["episodes"]
    assert np.allclose(record["preferences"], test["preferences"])
    for row in compare_to_means(test["vector_return"], record):
        assert row["ok"], f"ω = {row['preference']}: test {row['recorded']:.0f}, replays {row['now']:.0f}"


@pytest.mark.parametrize("exact", [True, False], ids=["exact", "statistical"])
def test_a_network_swapped_for_another_seeds_fails_its_replay(exact, one_torch_thread):
    """Seed 1's network in the place of seed 0's fails on its weights and on its episodes, in both paths."""
    from moirl_lite.nets import load_actor
    from moirl_lite.replay import check_replay

    other, _ = load_actor(project_root() / "data/mujoco/halfcheetah/moiq_beta5_seed1.pt")
    check = check_replay(other, _replay("halfcheetah", "moiq_beta5_seed0"), exact=exact)
    assert check["path"] == ("exact" if exact else "statistical") and not check["same_arithmetic"]
    assert "weights" in check["problems"][0] and len(check["problems"]) >= 2  # and the episodes differ


def test_exact_replay_catches_a_changed_episode_and_statistical_replay_a_changed_mean(one_torch_thread):
    from moirl_lite.nets import load_actor
    from moirl_lite.replay import check_replay, compare_statistically

    actor, _ = load_actor(project_root() / "data/mujoco/hopper/expert_2.pt")
    record = _replay("hopper", "expert_2")
    assert check_replay(actor, record, exact=True)["ok"] or not check_replay(actor, record)["same_arithmetic"]
    nudged = {**record, "vector_returns": [[[r[0] + 1e-3, *r[1:]] for r in record["vector_returns"][0]]]}
    if check_replay(actor, record)["same_arithmetic"]:
        assert not check_replay(actor, nudged, exact=True)["ok"]  # 1e-3 in one objective is not exact
    shifted = {**record, "vector_returns": [[[r[0] + 50, *r[1:]] for r in record["vector_returns"][0]]]}
    (same,), (moved,) = compare_statistically(record, record), compare_statistically(shifted, record)
    assert same["ok"] and same["z"] == 0 and not moved["ok"]  # 50 x-return is many standard errors of this expert


def test_mean_scalar_returns_weigh_each_preferences_episodes_by_its_own_weights():
    from moirl_lite.replay import mean_scalar_returns

    episodes = {"preferences": [[1.0, 0.0], [0.25, 0.75]],
                "vector_returns": [[[2.0, -4.0], [4.0, -4.0]], [[8.0, 0.0], [0.0, -4.0]]]}
    assert mean_scalar_returns(episodes) == pytest.approx([3.0, 0.5 * (2.0 - 3.0)])


def test_digests_tell_networks_and_arithmetic_apart():
    import torch

    from moirl_lite.nets import Actor
    from moirl_lite.replay import action_digest, weights_digest

    torch.manual_seed(0)
    a, b = Actor(3, 2, 2, (8, 8)), Actor(3, 2, 2, (8, 8))
    b.load_state_dict(a.state_dict())
    assert weights_digest(a) == weights_digest(b) and action_digest(a, [[0.5, 0.5]]) == action_digest(b, [[0.5, 0.5]])
    with torch.no_grad():
        b.net[-1].bias[0] += 1e-5  # the 6th digit of one action's mean
    assert weights_digest(a) != weights_digest(b)
    assert action_digest(a, [[0.5, 0.5]]) != action_digest(b, [[0.5, 0.5]])


def test_record_frames_follows_a_runner_with_the_tracking_camera():
    from moirl_lite.config import project_root
    from moirl_lite.evaluate import actor_policy, record_frames
    from moirl_lite.nets import load_actor

    runner, _ = load_actor(project_root() / "data/mujoco/halfcheetah/expert_0.pt")  # ~6 m/s: 7 m in 120 steps

    def robot_pixels(frame):  # the cheetah is tan (red > green > blue); the floor is green-white and black
        r, g, b = (frame[..., i].astype(int) for i in range(3))
        return int(((r > g + 20) & (g > b + 20)).sum())

    tracked, _ = record_frames(actor_policy(runner), "mo-halfcheetah-v5", [0.9, 0.1], steps=120, every=120,
                               size=(96, 72))
    fixed, _ = record_frames(actor_policy(runner), "mo-halfcheetah-v5", [0.9, 0.1], steps=120, every=120,
                             size=(96, 72), camera=None)
    assert robot_pixels(tracked[0]) > 20 and robot_pixels(fixed[0]) > 20  # both start on the robot
    assert robot_pixels(tracked[-1]) > 20  # the tracking camera still shows it
    assert robot_pixels(fixed[-1]) < robot_pixels(fixed[0]) / 4  # the default view has lost it
