"""GAIL (moirl_lite.agents.gail): the absorbing state, the expert pairs, the rewards, and a seeded run that must
recover one expert of continuous DST before GAIL's numbers may be compared with anything (issue 26)."""

import numpy as np
import pytest
import torch
import two_ways

from moirl_lite.agents.gail import (
    MIN_STD,
    AbsorbingState,
    Discriminator,
    GAILConfig,
    expert_pairs,
    ppo_policy,
    train_gail,
    train_infogail,
)
from moirl_lite.config import project_root
from moirl_lite.demos import Demonstrations, collect_demonstrations, concatenate
from moirl_lite.envs import PreferenceEnv, make_env
from moirl_lite.envs.continuous_dst import ENV_ID
from moirl_lite.evaluate import evaluate, normalized_scores
from moirl_lite.experiment import expert_scores, random_scores
from moirl_lite.metrics import nmi

DEMOS = project_root() / "data/dst/demos.npz"


def test_the_absorbing_state_runs_every_episode_to_the_time_limit():
    env = AbsorbingState(PreferenceEnv(make_env(ENV_ID), [0.1, 0.9]), time_limit=100)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,) and obs[-1] == 0
    steps, absorbed, record = 0, [], None
    while True:
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.999], np.float32))  # straight down
        steps += 1
        absorbed.append(obs[-1])
        record = info.get("episode", record)
        assert not terminated
        if truncated:
            break
    assert steps == 100 and absorbed[0] == 0 and all(a == 1 for a in absorbed[1:])  # the treasure is one step down
    assert np.allclose(record["vector_return"], [0.7, -1.0])  # the task's own return is kept


def test_a_time_limit_shorter_than_the_tasks_ends_live_episodes_too():
    env = AbsorbingState(PreferenceEnv(make_env(ENV_ID), [0.1, 0.9]), time_limit=5)
    env.reset(seed=0)
    ends = [env.step(np.array([0.999, 0.0], np.float32))[3] for _ in range(5)]  # along the surface: no treasure
    assert ends == [False, False, False, False, True]


def test_expert_pairs_follow_each_ended_demonstration_with_absorbing_pairs_to_the_limit():
    demos = Demonstrations.load(DEMOS, env_id=ENV_ID)
    obs, act = expert_pairs(demos, [0.5, 0.5])
    mine = np.all(np.isclose(demos.preference, [0.5, 0.5]), axis=1)
    assert len(obs) == demos.lengths[mine].sum() and obs.shape[1] == 2
    obs_abs, act_abs = expert_pairs(demos, [0.5, 0.5], time_limit=100)
    assert len(obs_abs) == 100 * mine.sum() and obs_abs.shape[1] == 3  # every DST demonstration ends at a treasure
    flagged = obs_abs[:, -1] == 1
    assert flagged.sum() == len(obs_abs) - len(obs) and np.all(act_abs[flagged] == 0) and np.all(obs_abs[flagged, :2] == 0)
    with pytest.raises(ValueError, match="No demonstrations"):
        expert_pairs(demos, [0.3, 0.7])


def test_the_two_rewards_are_softplus_and_the_logit_of_one_discriminator():
    torch.manual_seed(0)
    disc = Discriminator(2, 2, (8,))
    obs, act = np.random.default_rng(0).normal(size=(5, 2)), np.zeros((5, 2))
    logit = disc.reward(obs, act, "logit")
    np.testing.assert_allclose(disc.reward(obs, act, "positive"), np.log1p(np.exp(logit)), rtol=1e-5)


@pytest.mark.parametrize("obs_norm", ["none", "demos"])
def test_gail_recovers_a_single_expert_of_continuous_dst(obs_norm):
    """Correctness before comparison: GAIL imitates the [0.5, 0.5] expert (treasure 14.0 in 7 steps) with
    normalized return >= 0.9 on held-out episodes, seed 0, 32 k environment steps (about 35 s), with PPO's
    inputs as they are and standardized by the demonstrations (the robots' setting)."""
    demos = Demonstrations.load(DEMOS, env_id=ENV_ID)
    w = [0.5, 0.5]
    ppo, _ = train_gail(ENV_ID, w, demos, GAILConfig(steps=32_768, rollout=1024, seed=0, obs_norm=obs_norm))
    rolls = evaluate(ppo_policy(ppo), ENV_ID, [w], episodes=10)[0]
    score = normalized_scores([rolls.scalar_returns.mean()], random_scores(ENV_ID, [w]), expert_scores(demos, [w]))
    assert score[0] >= 0.9, (score, rolls.vector_returns.mean(0))


def test_ppo_can_read_its_inputs_standardized_by_the_experts_states():
    """obs_norm="demos": the policy's first map sends the experts' mean live state to 0 and their spread to 1
    (at least MIN_STD), and leaves the absorbing flag and InfoGAIL's code as they are."""
    from moirl_lite.agents.gail import _adversarial, absorbed

    demos = Demonstrations.load(DEMOS, env_id=ENV_ID)
    config = GAILConfig(steps=64, rollout=64, disc_epochs=1, obs_norm="demos")
    e_obs, e_act = expert_pairs(demos, [0.9, 0.1], config.time_limit)
    ppo = _adversarial(ENV_ID, [0.9, 0.1], e_obs, e_act, config, n_codes=2, info_weight=1.0)[0]
    live = e_obs[~absorbed(e_obs)]
    x = torch.as_tensor(np.c_[live, np.zeros((len(live), 1)), np.ones((len(live), 1))], dtype=torch.float32)
    z = ppo.policy.features_extractor(x)
    np.testing.assert_allclose(z[:, :2].mean(0), 0.0, atol=1e-5)
    spread = live[:, :2].std(0)
    np.testing.assert_allclose(z[:, :2].std(0, unbiased=False), spread / np.maximum(spread, MIN_STD), rtol=1e-4)
    assert z[:, 2:].tolist() == x[:, 2:].tolist()  # flag 0, code one-hot [0, 1]


def test_a_dimension_the_experts_never_vary_is_not_magnified():
    """Standardized by a spread of 0 (+1e-3), a constant dimension would turn a 0.3 deviation into 300."""
    disc = Discriminator(1, 1, mean=[0.0, 0.0], std=[0.0, 2.0])
    assert disc.std.tolist() == pytest.approx([MIN_STD, 2.0])


def test_gail_follows_an_expert_whose_sideways_action_never_varies():
    """The bug MIN_STD fixes, end to end (tests/two_ways.py, seed 0, 6 k steps, about 20 s): the expert always
    moves right with a sideways action of exactly 0. Divided by a spread of 1e-3, that dimension alone told D
    the policy apart, and GAIL walked left (total Δx −0.45 at 6 k steps; the expert's is +2); now it walks
    right (+1.3)."""
    two_ways.register()
    expert = lambda obs, w: np.array([1.0 if w[0] > 0.5 else -1.0, 0.0], np.float32)
    demos = concatenate(*[collect_demonstrations(expert, two_ways.ENV_ID, w, episodes=5, seed=i)
                          for i, w in enumerate(two_ways.PREFS)])
    config = GAILConfig(steps=6144, rollout=1024, absorbing=False, time_limit=20, seed=0)
    ppo, _ = train_gail(two_ways.ENV_ID, two_ways.PREFS[0], demos, config)
    rolls = evaluate(ppo_policy(ppo), two_ways.ENV_ID, [two_ways.PREFS[0]], episodes=3)[0]
    assert rolls.vector_returns[:, 0].mean() > 0.5, rolls.vector_returns[:, 0]


def two_way_demos(episodes: int):
    """Two noisy experts of tests/two_ways.py that leave the start in opposite directions, seeded."""
    two_ways.register()
    noise = np.random.default_rng(0)

    def expert(obs, w):
        forward = (1.0 if w[0] > 0.5 else -1.0) * 0.8 + noise.normal(0, 0.2)
        return np.clip([forward, noise.normal(0, 0.3)], -1, 1).astype(np.float32)

    return concatenate(*[collect_demonstrations(expert, two_ways.ENV_ID, w, episodes=episodes, seed=i)
                         for i, w in enumerate(two_ways.PREFS)])


def test_infogail_gives_each_of_two_well_separated_experts_its_own_code():
    """Correctness before comparison (issue 26): on tests/two_ways.py, two noisy experts that leave the start in
    opposite directions, InfoGAIL's two codes go one each way (NMI of code against direction >= 0.9), seed 0,
    16 k steps. With the discriminator's "logit" reward this held on 4 of 4 seeds; with the "positive" one,
    on 1 of 4 (both codes went one way, apart only by speed)."""
    demos = two_way_demos(episodes=5)
    config = GAILConfig(steps=16_000, rollout=1000, absorbing=False, time_limit=20, seed=0, reward="logit")
    ppo, _, _ = train_infogail(two_ways.ENV_ID, two_ways.PREFS, demos, config, info_weight=1.0)
    codes, sides = [], []
    for c in range(2):
        dx = evaluate(ppo_policy(ppo, c, 2), two_ways.ENV_ID, [two_ways.PREFS[0]], episodes=5)[0].vector_returns[:, 0]
        codes += [c] * len(dx)
        sides += list((dx > 0).astype(int))
    assert nmi(codes, sides) >= 0.9, (codes, sides)


def test_ess_infogail_ties_each_code_to_the_preference_of_its_labelled_demonstration():
    """Ess-InfoGAIL (issue 26): on tests/two_ways.py with one labelled demonstration per direction ("low"), code 0
    goes the way of preference 0's expert and code 1 the other way: a fixed correspondence, which InfoGAIL has
    not (seed 0, 8 k steps; seeds 0 to 2 did at 8 k and 16 k steps)."""
    from moirl_lite import annotation
    from moirl_lite.agents.gail import train_ess_infogail

    demos = two_way_demos(episodes=10)
    low = annotation.apply_regime(demos, "low", 0)
    config = GAILConfig(steps=8_000, rollout=1000, absorbing=False, time_limit=20, seed=0, reward="logit")
    ppo, _, _ = train_ess_infogail(two_ways.ENV_ID, two_ways.PREFS, low, config)
    dx = [evaluate(ppo_policy(ppo, c, 2), two_ways.ENV_ID, [two_ways.PREFS[0]], episodes=3)[0].vector_returns[:, 0]
          for c in range(2)]
    assert dx[0].mean() > 0.5 and dx[1].mean() < -0.5, dx


def test_labelled_pairs_are_the_annotated_demonstrations_under_their_labels():
    from moirl_lite import annotation
    from moirl_lite.agents.gail import labelled_pairs

    demos = Demonstrations.load(DEMOS)
    prefs = np.unique(demos.preference, axis=0)[::-1]  # [0.9, 0.1] first
    low = annotation.apply_regime(demos, "low", 0)  # one annotated trajectory per preference
    obs, act, code = labelled_pairs(low, prefs)
    mine = [low.lengths[low.annotated & np.all(np.isclose(low.label, w), axis=1)].sum() for w in prefs]
    assert np.bincount(code).tolist() == mine and len(obs) == len(act) == sum(mine)
    with pytest.raises(ValueError, match="No annotated demonstration is labelled"):
        labelled_pairs(low, [*prefs, [0.3, 0.7]])


def test_train_gail_on_the_command_line_writes_results_resumes_and_is_recognised_as_done(tmp_path):
    """``train --algo gail``: the learners' results format and provenance, a resumed run that only adds steps,
    and the configuration the sweep runner compares (moirl_lite.sweep.is_done)."""
    import json

    from moirl_lite import cli

    base = ["train", "--algo", "gail", "--config", str(project_root() / "configs/dst/gail.json"), "--preferences",
            "0.5,0.5", "--demos", str(DEMOS), "--seed", "0", "--eval-every", "1024", "--checkpoint-every", "1024",
            "--test-episodes", "2", "--run-dir", str(tmp_path / "run")]
    first = [*base, "--steps", "2048", "--results", str(tmp_path / "a.json")]
    assert cli.main(first) == 0
    a = json.loads((tmp_path / "a.json").read_text())
    assert a["provenance"]["config"] == json.loads(json.dumps(cli.planned_train_config(cli.parser().parse_args(first))))
    res = a["results"]
    assert res["algo"] == "gail" and [h["step"] for h in res["history"]] == [1024, 2048] and res["resumed_from"] is None
    assert len(res["test"]["normalized_return"]) == 1 and res["test"]["episodes"] == 2
    assert cli.main([*base, "--steps", "3072", "--results", str(tmp_path / "b.json")]) == 0
    b = json.loads((tmp_path / "b.json").read_text())["results"]
    assert b["resumed_from"] == 2048 and [h["step"] for h in b["history"]] == [1024, 2048, 3072]
    assert b["history"][:2] == res["history"]


@pytest.mark.parametrize("extra, message", [
    (["--preferences", "0.5,0.5;0.1,0.9"], "one --preferences"),
    (["--preferences", "0.5,0.5", "--beta", "3"], "does not take --beta"),
    (["--preferences", "0.5,0.5", "--regime", "low"], "--regime as-is"),
    (["--preferences", "0.5,0.5", "--actor-out", "a.pt"], "does not take --actor-out"),
])
def test_train_gail_refuses_what_it_cannot_do_in_one_line(tmp_path, capsys, extra, message):
    from moirl_lite import cli

    argv = ["train", "--algo", "gail", "--config", str(project_root() / "configs/dst/gail.json"), "--demos",
            str(DEMOS), "--results", str(tmp_path / "r.json"), *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and not (tmp_path / "r.json").exists()


def test_best_assignment_gives_each_preference_the_code_that_plays_it_best():
    from moirl_lite.experiment import best_assignment

    assert best_assignment([[0.1, 0.9], [0.8, 0.2]]) == [1, 0]  # preference 0 is code 1's, preference 1 code 0's
    # one to one: code 0 plays both preferences best, but preference 1 loses less by taking code 2
    assert best_assignment([[1.0, 0.9, 0.0], [0.0, 0.0, 1.0], [0.0, 0.8, 0.0]]) == [0, 2, 1]


@pytest.mark.parametrize("algo, regime", [("infogail", "as-is"), ("ess_infogail", "low")])
def test_train_infogail_on_the_command_line_records_its_codes_and_both_nmi_protocols(tmp_path, algo, regime):
    """``train --algo infogail|ess_infogail``: every evaluation says which code played which preference (always
    0, 1, 2 for Ess-InfoGAIL, which is taught them), and --disentangle adds Table 1's NMI/ENT under the
    mean-action and the sampled protocol."""
    import json

    from moirl_lite import cli

    argv = ["train", "--algo", algo, "--config", str(project_root() / "configs/dst/infogail.json"), "--regime", regime,
            "--preferences", "0.9,0.1;0.5,0.5;0.1,0.9", "--demos", str(DEMOS), "--steps", "2048", "--eval-every",
            "1024", "--test-episodes", "1", "--disentangle", "3", "--results", str(tmp_path / "r.json")]
    assert cli.main(argv) == 0
    res = json.loads((tmp_path / "r.json").read_text())["results"]
    assert res["algo"] == algo and [h["step"] for h in res["history"]] == [1024, 2048]
    assert res["annotated"] == (3 if regime == "low" else 30)
    for block in (*res["history"], res["best"], res["test"], res["final"]):
        assert sorted(block["codes"]) == [0, 1, 2] and (algo == "infogail" or block["codes"] == [0, 1, 2])
    assert not any("paths" in h for h in res["history"])
    assert all(len(res[b]["paths"]) == 3 for b in ("best", "test", "final"))  # DST keeps Figure 1c's paths
    assert len(res["test"]["normalized_return"]) == 3
    assert set(res["disentanglement"]) == {"mean action", "sampled"}
    assert all(0.0 <= d["nmi"] <= 1.0 and d["episodes"] == 3 for d in res["disentanglement"].values())


@pytest.mark.parametrize("extra, message", [
    (["--preferences", "0.5,0.5"], "at least two --preferences"),
    (["--preferences", "0.5,0.5;0.2,0.8"], "--demos"),  # 0.2,0.8 made none of the demonstrations
    (["--preferences", "0.5,0.5,0.0;0.1,0.9,0.0"], "objectives"),
    (["--preferences", "0.9,0.1;0.5,0.5;0.1,0.9", "--regime", "low"], "--regime as-is"),
])
def test_train_infogail_refuses_what_it_cannot_do_in_one_line(tmp_path, capsys, extra, message):
    from moirl_lite import cli

    argv = ["train", "--algo", "infogail", "--config", str(project_root() / "configs/dst/infogail.json"), "--demos",
            str(DEMOS), "--results", str(tmp_path / "r.json"), *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and not (tmp_path / "r.json").exists(), err


def test_gail_config_refuses_unknown_and_bad_settings():
    with pytest.raises(ValueError, match="unknown setting 'rollouts'"):
        GAILConfig.from_dict({"rollouts": 5})
    with pytest.raises(ValueError, match="reward="):
        GAILConfig(reward="wasserstein")
    with pytest.raises(ValueError, match="info_reward="):
        GAILConfig(info_reward="entropy")
    with pytest.raises(ValueError, match="obs_norm="):
        GAILConfig(obs_norm="running")
    with pytest.raises(ValueError, match="steps=0"):
        GAILConfig(steps=0)
