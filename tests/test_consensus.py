"""The reward check of Chapter 6.4: every expert's demonstrations under a learned and the true reward."""

import json

import numpy as np
import pytest
import torch

from moirl_lite.agents.iq import MOIQ
from moirl_lite.cli import run
from moirl_lite.consensus import agrees, episode_returns, learner_config, load_learner, reward_check
from moirl_lite.demos import Demonstrations
from moirl_lite.provenance import read_results
from moirl_lite.train import expert_batch_source, load_checkpoint

TINY = ["--steps", "300", "--warmup", "100", "--hidden", "16,16", "--batch-size", "32", "--eval-every", "150",
        "--no-progress"]


def test_episode_returns_sums_each_episode_and_averages_each_experts_episodes():
    # 3 episodes of 2, 1 and 2 steps; experts 1, 0, 1
    episode, expert = np.array([0, 0, 1, 2, 2]), np.array([1, 0, 1])
    rewards = np.array([[1.0, 2.0, 10.0, 3.0, 4.0], [0.0, 0.0, -1.0, 1.0, 1.0]])
    got = episode_returns(rewards, episode, expert, 2)
    np.testing.assert_allclose(got, [[10.0, (3.0 + 7.0) / 2], [-1.0, 1.0]])
    assert agrees(got) == [True, True] and agrees(got[::-1]) == [False, False]
    with pytest.raises(ValueError, match="every expert"):
        episode_returns(rewards, episode, expert, 3)


def tiny_demos(rng, prefs, per_expert=2, length=5) -> Demonstrations:
    n = len(prefs) * per_expert
    T = n * length
    pref = np.repeat(np.asarray(prefs, float), per_expert, axis=0)
    return Demonstrations(env_id="moirl_lite/ContinuousDST-v0", obs=rng.uniform(0, 1, (T, 2)),
                          act=rng.uniform(-1, 1, (T, 2)), reward=rng.normal(size=(T, 2)),
                          next_obs=rng.uniform(0, 1, (T, 2)), terminated=np.zeros(T, bool), truncated=np.zeros(T, bool),
                          lengths=np.full(n, length), preference=pref, label=pref, annotated=np.ones(n, bool))


def test_reward_check_scores_each_expert_under_each_preferences_own_reward():
    prefs = [[0.8, 0.2], [0.3, 0.7]]  # W ≠ Wᵀ: a transposed product would not pass
    demos = tiny_demos(np.random.default_rng(0), prefs)
    torch.manual_seed(0)
    agent = MOIQ(2, 2, prefs, hidden=(8, 8))
    out = reward_check(agent, demos, prefs, seed=3)
    W, R = np.asarray(prefs), demos.vector_returns()
    np.testing.assert_allclose(out["true"], [[(R[2 * k:2 * k + 2] @ w).mean() for k in range(2)] for w in W])
    torch.manual_seed(3)  # the same policy samples for V(s')
    with torch.no_grad():
        r = agent.all_rewards(expert_batch_source(demos, prefs))
    per_step = [(r[j] @ torch.as_tensor(W[j], dtype=torch.float32)).numpy() for j in range(2)]
    by_episode = [[s.reshape(4, 5).sum(1)[2 * k:2 * k + 2].mean() for k in range(2)] for s in per_step]
    np.testing.assert_allclose(out["learned"], by_episode, rtol=1e-5)
    assert out["learned_agrees"] == agrees(out["learned"]) and out["consensus"] > 0 and out["reward_norm"] > 0


def test_reward_check_command_reads_a_runs_checkpoint_and_refuses_an_expert_run(tmp_path):
    e = [tmp_path / f"e{i}.pt" for i in range(2)]
    for i, w in enumerate(["0.9,0.1", "0.1,0.9"]):
        run(["train-expert", "--preference", w, "--seed", str(i), *TINY, "--out", str(e[i]),
             "--run-dir", str(tmp_path / f"expert{i}")])
    demos = tmp_path / "d.npz"
    run(["collect", "--experts", *map(str, e), "--episodes", "2", "--out", str(demos)])
    run(["train", "--algo", "moiq", "--preferences", "0.9,0.1;0.1,0.9", "--demos", str(demos), *TINY,
         "--run-dir", str(tmp_path / "run"), "--no-sweep"])
    checkpoint = tmp_path / "run" / "checkpoint.pt"
    run(["reward-check", "--checkpoint", str(checkpoint), "--demos", str(demos), "--results", str(tmp_path / "r.json")])
    written = read_results(tmp_path / "r.json")
    state = load_checkpoint(checkpoint)
    config = learner_config(state)
    loaded = Demonstrations.load(demos)
    again = reward_check(load_learner(state, config, loaded), loaded, config.preferences, policy_episodes=3)
    assert written["results"]["reward_check"] == json.loads(json.dumps(again))  # the same numbers, written
    assert written["provenance"]["config"]["step"] == 300 and written["provenance"]["config"]["run"]["algo"] == "moiq"
    with pytest.raises(ValueError, match="sac run; only moiq"):
        run(["reward-check", "--checkpoint", str(tmp_path / "expert0" / "checkpoint.pt"), "--demos", str(demos)])


def test_reward_check_plays_the_agents_own_policy():
    from moirl_lite.demos import collect_demonstrations, concatenate
    from moirl_lite.evaluate import actor_policy

    prefs = [[0.8, 0.2], [0.3, 0.7]]
    demos = tiny_demos(np.random.default_rng(1), prefs, length=40)
    torch.manual_seed(0)
    agent = MOIQ(2, 2, prefs, hidden=(8, 8), absorbing=True)
    out = reward_check(agent, demos, prefs, seed=5, policy_episodes=2)
    plays = concatenate(*(collect_demonstrations(actor_policy(agent.actor), demos.env_id, w, 2, seed=5) for w in prefs))
    np.testing.assert_allclose(out["policy_length"], plays.lengths.reshape(2, 2).mean(1))
    np.testing.assert_allclose(out["policy_true"], (plays.vector_returns() @ np.asarray(prefs).T).reshape(2, 2, 2)
                               .mean(1).diagonal())  # episode i of preference j under ω_j
    as_demos = reward_check(agent, plays, prefs, seed=5)["learned"]  # each preference's own episodes: the diagonal
    np.testing.assert_allclose(out["policy_learned"], np.diag(as_demos))
    assert out["policy_episodes"] == 2
    no_play = reward_check(agent, demos, prefs, seed=5)
    assert "policy_learned" not in no_play and no_play["learned"] == out["learned"]


def test_a_fall_earns_the_absorbing_reward_for_the_steps_left_to_the_time_limit():
    from moirl_lite.consensus import _scored, absorbing_rewards

    prefs = [[0.8, 0.2], [0.3, 0.7]]
    demos = tiny_demos(np.random.default_rng(3), prefs, per_expert=2, length=5)
    demos.terminated[demos.starts[[0, 3]] + 4] = True  # episodes 0 (expert 0) and 3 (expert 1) fall at step 5
    torch.manual_seed(0)
    agent = MOIQ(2, 2, prefs, hidden=(8, 8), absorbing=True)
    W = np.asarray(prefs)
    padded, *_ = _scored(agent, demos, W, seed=1, limit=8)
    plain, *_ = _scored(agent, demos, W, seed=1, limit=8, pad=False)
    # 3 steps left in one of each expert's two episodes: 1.5 on average, at each row's absorbing reward
    np.testing.assert_allclose(padded - plain, np.outer(absorbing_rewards(agent, W), [1.5, 1.5]))
    assert absorbing_rewards(agent, W) @ [1.0, 1.0] != 0  # the padding is exercised


def test_steps_after_falls_count_only_the_episodes_that_fell():
    from moirl_lite.consensus import steps_after_falls

    prefs = [[0.8, 0.2], [0.3, 0.7]]
    plays = tiny_demos(np.random.default_rng(2), prefs, per_expert=2, length=5)
    plays.terminated[plays.starts[[0, 3]] + 4] = True  # episodes 0 and 3 fell at step 5 of 8
    np.testing.assert_array_equal(steps_after_falls(plays, 8), [3, 0, 0, 3])
    plays.terminated[:] = False
    np.testing.assert_array_equal(steps_after_falls(plays, 8), [0, 0, 0, 0])
