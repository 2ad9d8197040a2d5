"""SAC, IQ-Learn / MOIQ (Eq. 8, 9) and the training loop: known answers, determinism, resume, NaN (Chapter 4)."""

import time

from dataclasses import replace

import numpy as np
import pytest
import torch

from moirl_lite import annotation
from moirl_lite.agents import MOIQ, Batch, ReplayBuffer, chi2_regularizer, consensus_penalty, inverse_soft_bellman
from moirl_lite.agents.buffer import preference_rows
from moirl_lite.demos import collect_demonstrations, concatenate
from moirl_lite.envs.continuous_dst import ENV_ID
from moirl_lite.train import TrainConfig, TrainingDiverged, sample_balanced, train

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]


def scripted(obs, pref):  # go right until column 1 + 8ω₁, then straight down
    return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)


@pytest.fixture(scope="module")
def demos():
    return concatenate(*[collect_demonstrations(scripted, ENV_ID, w, episodes=2, seed=i) for i, w in enumerate(PREFS)])


def random_batch(B=7, obs_dim=2, act_dim=2, d=2, n=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(torch.rand(B, obs_dim, generator=g) * 11, torch.rand(B, act_dim, generator=g) * 2 - 1,
                 torch.randn(B, d, generator=g), torch.rand(B, obs_dim, generator=g) * 11,
                 (torch.rand(B, generator=g) < 0.3).float(), torch.randint(n, (B,), generator=g))


def test_inverse_soft_bellman_on_a_batch():
    q = torch.tensor([[1.0, 2.0], [3.0, -1.0]])
    v = torch.tensor([[0.5, 1.0], [2.0, 2.0]])
    done = torch.tensor([0.0, 1.0])
    r = inverse_soft_bellman(q, v, done, 0.9)
    np.testing.assert_allclose(r.numpy(), [[1 - 0.45, 2 - 0.9], [3.0, -1.0]])


def test_consensus_penalty_known_values():
    r = torch.tensor([[[0.0, 0.0]], [[3.0, 4.0]], [[0.0, 1.0]]])  # n = 3 preferences, one row
    own = torch.tensor([0])
    assert float(consensus_penalty(r, own)) == pytest.approx(0 + 5 + 1, abs=1e-5)
    assert float(consensus_penalty(r, torch.tensor([1]))) == pytest.approx(5 + 0 + np.sqrt(9 + 9), abs=1e-5)
    same = torch.ones(3, 4, 2)
    assert float(consensus_penalty(same, torch.tensor([0, 1, 2, 0]))) == pytest.approx(0.0, abs=1e-5)


def test_consensus_penalty_moves_only_the_rewards_it_is_told_to():
    own = torch.tensor([0])
    for grad, moved in (("all", {0, 1, 2}), ("own", {0}), ("others", {1, 2})):
        r = torch.tensor([[[0.0, 0.0]], [[3.0, 4.0]], [[0.0, 1.0]]], requires_grad=True)
        value = consensus_penalty(r, own, grad)
        assert float(value) == pytest.approx(6.0, abs=1e-5)  # the same penalty whichever way it pulls
        value.backward()
        assert {j for j in range(3) if r.grad[j].abs().sum() > 0} == moved
    with pytest.raises(ValueError, match="grad must be one of"):
        consensus_penalty(r, own, "mine")


def test_chi2_regularizer_known_values_and_what_it_leaves_free():
    r = torch.tensor([[3.0, 4.0], [1.0, -1.0]], requires_grad=True)
    w = torch.tensor([[0.5, 0.5], [0.5, 0.5]])
    assert float(chi2_regularizer(r, w)) == pytest.approx((3.5**2 + 0.0) / 2)
    assert float(chi2_regularizer(r, w, "vector")) == pytest.approx((25 + 2) / 2)
    chi2_regularizer(r, w).backward()  # the weighted ψ cannot see r along (1, −1), which ω is orthogonal to
    assert float(r.grad[1].abs().sum()) == 0.0 and float(r.grad[0] @ torch.tensor([1.0, -1.0])) == 0.0
    with pytest.raises(ValueError, match="kind must be one of"):
        chi2_regularizer(r, w, "l1")


def test_vector_regularizer_bounds_the_reward_directions_that_omega_does_not_see():
    """Same start, same data: the weighted ψ leaves the rewards' ω-orthogonal parts to drift, the vector ψ does not."""
    batch = random_batch(64, seed=5)
    expert = Batch(*[x[:32] for x in vars(batch).values()])
    policy = Batch(*[x[32:] for x in vars(batch).values()])
    free = {}
    for kind in ("weighted", "vector"):
        agent = make_moiq(PREFS, beta=0.0, critic_lr=3e-3, regularizer=kind)
        for _ in range(300):
            agent.update(expert, policy)
        r_own = agent.all_rewards(batch).detach()[batch.pref, torch.arange(len(batch))]  # each row's own reward
        w = agent.preferences[batch.pref]
        orth = torch.stack([w[:, 1], -w[:, 0]], -1)  # ⟂ ω in two dimensions
        free[kind] = float(((r_own * orth).sum(-1) ** 2).mean())
    assert free["vector"] < 0.2 * free["weighted"]


def make_moiq(prefs, beta, loss="value", seed=0, **kw):
    torch.manual_seed(seed)
    return MOIQ(2, 2, prefs, beta=beta, hidden=(16, 16), loss=loss, obs_low=[0, 0], obs_high=[11, 11], **kw)


def test_batched_rewards_equal_one_preference_at_a_time():
    agent = make_moiq(PREFS, beta=5.0)
    batch = random_batch()
    n, B = 3, len(batch)
    torch.manual_seed(1)
    rewards = agent.all_rewards(batch)
    torch.manual_seed(1)  # the same actions ã′, drawn as forward() draws them
    W = agent.preferences
    a2, logp2 = agent.actor.sample(torch.cat([batch.next_obs.repeat(n, 1), batch.obs]),
                                   torch.cat([W.repeat_interleave(B, 0), W[batch.pref]]))
    for j in range(n):  # one preference at a time
        wj = W[j].expand(B, -1)
        rows = slice(j * B, (j + 1) * B)
        v_next = agent.critic_target(batch.next_obs, a2[rows], wj)[0] - agent.alpha * logp2[rows, None]
        expected = agent.critic(batch.obs, batch.act, wj)[0] - 0.99 * (1 - batch.done)[:, None] * v_next
        np.testing.assert_allclose(rewards[j].detach().numpy(), expected.detach().numpy(), atol=1e-5)


@pytest.mark.parametrize("variant", ["value", "v0"])
def test_one_preference_is_iq_learn(variant):
    """With one ω and β = 0 the loss is IQ-Learn's, written out for the scalar critic q = ωᵀQ."""
    w = torch.tensor([0.3, 0.7])
    agent = make_moiq([w.tolist()], beta=0.0, loss=variant)
    expert, policy = random_batch(5, n=1, seed=2), random_batch(6, n=1, seed=3)
    torch.manual_seed(4)
    loss, parts = agent.critic_loss(expert, policy)
    torch.manual_seed(4)
    obs = torch.cat([expert.obs, policy.obs])
    act = torch.cat([expert.act, policy.act])
    nxt = torch.cat([expert.next_obs, policy.next_obs])
    done = torch.cat([expert.done, policy.done])
    W = w.expand(len(obs), -1)
    q = lambda net, s, a: (net(s, a, W)[0] * W).sum(-1)
    a_all, logp_all = agent.actor.sample(torch.cat([nxt, obs]), torch.cat([W, W]))
    (a2, a0), (logp2, logp0) = a_all.split(len(obs)), logp_all.split(len(obs))
    y = 0.99 * (1 - done) * (q(agent.critic_target, nxt, a2) - agent.alpha * logp2)
    r = q(agent.critic, obs, act) - y
    v = q(agent.critic, obs, a0) - agent.alpha * logp0
    second = (v - y).mean() if variant == "value" else (1 - 0.99) * v[:5].mean()
    expected = -r[:5].mean() + second + 0.5 * (r**2).mean()
    assert float(loss.detach()) == pytest.approx(float(expected.detach()), rel=1e-5, abs=1e-6)
    assert parts["consensus"] == 0.0


def test_absorbing_state_rows_and_rewards():
    """DAC's absorbing state: one s_abs row per terminal row; terminal rows bootstrap from V̄(s_abs, ω)."""
    agent = make_moiq(PREFS, beta=5.0, absorbing=True)
    batch = random_batch(9, seed=6)
    terminal = torch.nonzero(batch.done > 0).flatten()
    assert 0 < len(terminal) < len(batch)
    ext, source, is_abs = agent.with_absorbing(batch)
    assert len(ext) == len(batch) + len(terminal) and int(is_abs.sum()) == len(terminal)
    assert torch.equal(source[is_abs], terminal) and torch.equal(ext.pref[is_abs], batch.pref[terminal])
    torch.manual_seed(1)
    rewards = agent.forward(ext, is_abs)[0]
    torch.manual_seed(1)
    n, B = 3, len(ext)
    W = agent.preferences
    a2, logp2 = agent.actor.sample(torch.cat([ext.next_obs.repeat(n, 1), ext.obs]),
                                   torch.cat([W.repeat_interleave(B, 0), W[ext.pref]]))
    for j in range(n):
        wj = W[j].expand(B, -1)
        q = agent.critic(ext.obs, ext.act, wj)[0]
        v_next = agent.critic_target(ext.next_obs, a2[j * B:(j + 1) * B], wj)[0] - agent.alpha * logp2[j * B:(j + 1) * B, None]
        q_abs, v_abs = agent.critic.absorbing_value(wj), agent.critic_target.absorbing_value(wj)
        ends = ((ext.done > 0) | is_abs)[:, None]
        expected = torch.where(is_abs[:, None], q_abs, q) - 0.99 * torch.where(ends, v_abs, v_next)
        np.testing.assert_allclose(rewards[j].detach().numpy(), expected.detach().numpy(), atol=1e-5)
    plain = make_moiq(PREFS, beta=5.0)  # without the absorbing state nothing is added
    assert len(plain.with_absorbing(batch)[0]) == len(batch)


def test_absorbing_state_prices_early_termination():
    """Experts end after 20 steps on average: if the policy ends every step, s_abs's learned reward
    turns clearly negative; if it ends as often as the experts, it stays near 0.

    Without an absorbing state the value after termination is fixed at 0 whatever the data say;
    with it, ending more often than the experts is what IQ's occupancy matching makes cost
    (Kostrikov et al. 2019). The states are the same random draws for experts and policy.
    """
    absorbing_reward = {}
    for p_end in (1 / 20, 1.0):
        g = torch.Generator().manual_seed(7)

        def rows(B, p, g=g):
            b = random_batch(B, n=1, seed=int(torch.randint(1000, (1,), generator=g)))
            b.done = (torch.rand(B, generator=g) < p).float()
            return b
        agent = make_moiq([[0.5, 0.5]], beta=0.0, absorbing=True, critic_lr=3e-3)
        for _ in range(200):
            info = agent.update(rows(64, 1 / 20), rows(64, p_end))
        absorbing_reward[p_end] = info["absorbing_reward"]
    assert absorbing_reward[1.0] < -0.5
    assert abs(absorbing_reward[1 / 20]) < 0.2


def test_consensus_term_pulls_rewards_together():
    """Same start, same data: with β = 50 the preferences' rewards stay far closer than with β = 0."""
    batch = random_batch(64, seed=5)
    expert = Batch(*[x[:32] for x in vars(batch).values()])
    policy = Batch(*[x[32:] for x in vars(batch).values()])
    spread = {}
    for beta in (0.0, 50.0):
        agent = make_moiq(PREFS, beta=beta, critic_lr=3e-3)
        for _ in range(200):
            agent.update(expert, policy)
        spread[beta] = float(consensus_penalty(agent.all_rewards(batch), batch.pref).detach())
    assert spread[50.0] < 0.2 * spread[0.0]


def small(algo="moiq", **kw):
    base = dict(algo=algo, preferences=PREFS, steps=600, warmup=200, hidden=(16, 16), batch_size=32,
                eval_every=300, eval_episodes=1, checkpoint_every=100, seed=3)
    base.update(kw)
    return TrainConfig(**base)


def params(agent):
    return torch.cat([p.detach().flatten() for p in agent.actor.parameters()])


def test_buffer_keeps_each_preferences_rows_as_a_scan_finds_them():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(50, 2, 1, 2)

    def add(k):
        for _ in range(k):
            buf.add(rng.normal(size=2), rng.normal(size=1), rng.normal(size=2), rng.normal(size=2), False,
                    int(rng.integers(3)))

    def same_as_scan():
        kept, scanned = buf.preference_rows(3), preference_rows(buf.contents().pref, 3)
        return all(torch.equal(a, b) for a, b in zip(kept, scanned))

    add(30)
    assert same_as_scan() and sum(map(len, buf.preference_rows(3))) == 30
    restored = ReplayBuffer(50, 2, 1, 2)
    restored.load_state_dict(buf.state_dict())
    buf = restored  # a loaded buffer rebuilds its lists once, then extends them
    add(15)
    assert same_as_scan()
    add(20)  # wraps: old rows are overwritten
    assert buf.size == 50 and buf.pos == 15 and same_as_scan()
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    a = sample_balanced(buf.contents(), 31, 3, g1, buf.preference_rows(3))
    b = sample_balanced(buf.contents(), 31, 3, g2)
    assert torch.equal(a.obs, b.obs) and torch.bincount(a.pref, minlength=3).tolist() == [11, 10, 10]


@pytest.mark.parametrize("algo", ["moiq", "sac", "bc"])
def test_same_seed_same_result(demos, algo):
    cfg = small(algo, steps=400)
    a = train(cfg, demos if algo != "sac" else None, progress=False)
    b = train(cfg, demos if algo != "sac" else None, progress=False)
    assert torch.equal(params(a.agent), params(b.agent))
    assert a.history == b.history
    c = train(small(algo, steps=400, seed=4), demos if algo != "sac" else None, progress=False)
    assert not torch.equal(params(a.agent), params(c.agent))


@pytest.mark.parametrize("algo", ["moiq", "sac", "moiq_pa", "iq", "bc", "gail_sac"])
def test_resume_equals_uninterrupted(demos, tmp_path, algo):
    """Killed after 370 steps and run again, every algorithm ends where an uninterrupted run does (BC too:
    it has no episodes, so it checkpoints between any two steps)."""
    cfg = {"moiq_pa": small(algo, posterior_pretrain=20, posterior_batch=8),
           "iq": small(algo, preferences=PREFS[:1]),
           "gail_sac": small(algo, preferences=PREFS[:1], absorbing=True)}.get(algo, small(algo))
    d = {"sac": None, "moiq_pa": annotation.subsample(demos, 2, 1)}.get(algo, demos)
    whole = train(cfg, d, progress=False)
    part = train(cfg, d, run_dir=tmp_path, progress=False, stop_after=370)  # "killed" after 370 steps
    assert part.history == whole.history[:1]
    t0 = time.perf_counter()
    resumed = train(cfg, d, run_dir=tmp_path, progress=False)
    assert resumed.wall_time > time.perf_counter() - t0  # the killed call's training time is counted too
    assert resumed.resumed_from is not None and 0 < resumed.resumed_from <= 370
    assert torch.equal(params(resumed.agent), params(whole.agent))
    assert resumed.history == whole.history
    with pytest.raises(ValueError, match="different configuration"):
        train(replace(cfg, beta=1.0, seed=4), d, run_dir=tmp_path, progress=False)
    if d is not None:  # the same settings on other demonstrations (another file, or another regime) are refused
        other = d.select(np.arange(1, d.n_episodes))
        with pytest.raises(ValueError, match="other demonstrations"):
            train(cfg, other, run_dir=tmp_path, progress=False)
    if algo == "moiq_pa":
        assert all("posterior_accuracy" in h for h in resumed.history)


def test_nan_loss_is_reported_with_its_step(demos, monkeypatch, tmp_path):
    calls = {"n": 0}
    original = MOIQ.critic_loss

    def poisoned(self, expert, policy):
        loss, info = original(self, expert, policy)
        calls["n"] += 1
        if calls["n"] == 50:
            info["critic_loss"] = float("nan")
        return loss, info

    monkeypatch.setattr(MOIQ, "critic_loss", poisoned)
    with pytest.raises(TrainingDiverged, match="at step 250"):
        train(small(), demos, run_dir=tmp_path, progress=False)
    assert (tmp_path / "checkpoint.pt").exists()  # the last good checkpoint is kept


def test_wrong_preference_dimension_and_wrong_env_rejected(demos):
    with pytest.raises(ValueError, match="3 entries but there are 2 objectives"):
        train(small(preferences=[[0.2, 0.3, 0.5]]), demos, progress=False)
    with pytest.raises(ValueError, match="sums to"):
        small(preferences=[[0.2, 0.3]])
    other = concatenate(*[collect_demonstrations(scripted, ENV_ID, w, 1) for w in PREFS])
    other.env_id = "mo-hopper-v5"
    with pytest.raises(ValueError, match="from 'mo-hopper-v5'"):
        train(small(), other, progress=False)
    with pytest.raises(ValueError, match="not among the training preferences"):
        train(small(preferences=[[0.9, 0.1], [0.5, 0.5]]), demos, progress=False)


def test_bc_imitates_the_scripted_experts(demos):
    """Behaviour cloning on two demos per preference reproduces each expert's treasure (seeded)."""
    res = train(small("bc", steps=1500, hidden=(64, 64), lr=3e-3, eval_every=1500), demos, progress=False)
    want = demos.vector_returns()[::2, 0]
    got = [v[0] for v in res.history[-1]["vector_return"]]
    np.testing.assert_allclose(got, want)


def test_moiq_pa_needs_one_annotated_demonstration(demos):
    unlabelled = annotation.subsample(demos, 2, 0)
    with pytest.raises(ValueError, match="at least one annotated"):
        train(small("moiq_pa"), unlabelled, progress=False)


def test_moiq_pa_keeps_the_consensus_penalty_and_iq_has_none(demos):
    """MOIQ-PA is MOIQ with a posterior: same β. IQ-Learn is single-objective: no penalty."""
    from moirl_lite.envs.preference import make_env
    from moirl_lite.train import build_agent

    env = make_env(ENV_ID)
    for algo, expected in (("moiq", 3.0), ("moiq_pa", 3.0)):
        assert build_agent(small(algo, beta=3.0), env.observation_space, env.action_space).beta == expected
    iq = build_agent(small("iq", beta=3.0, preferences=[PREFS[0]]), env.observation_space, env.action_space)
    assert iq.beta == 0.0


def test_a_finished_run_continues_with_a_larger_budget(demos, tmp_path):
    short = train(small(steps=400), demos, run_dir=tmp_path, progress=False)
    rows = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["buffer"]["data"]["obs"]
    longer = train(small(steps=800), demos, run_dir=tmp_path, progress=False)
    assert longer.resumed_from == 400
    assert longer.history[: len(short.history)] == short.history and longer.history[-1]["step"] == 800
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert state["step"] == 800 and state["buffer"]["size"] == 800
    assert torch.equal(state["buffer"]["data"]["obs"][:400], rows)  # the first run's rows are kept, none overwritten
    with pytest.raises(ValueError, match="only a larger `steps`"):
        train(small(steps=400), demos, run_dir=tmp_path, progress=False)  # a smaller budget is not a continuation
    with pytest.raises(ValueError, match="different configuration"):
        train(small(steps=1200, beta=1.0), demos, run_dir=tmp_path, progress=False)


def test_observation_bounds_standardize_only_unbounded_dims():
    from types import SimpleNamespace

    import gymnasium as gym

    from moirl_lite.train import observation_bounds

    space = gym.spaces.Box(low=np.array([0.0, -np.inf, -np.inf], np.float32), high=np.array([10.0, np.inf, np.inf], np.float32))
    rng = np.random.default_rng(0)
    states = SimpleNamespace(obs=np.column_stack([rng.uniform(0, 10, 500), rng.normal(3, 8, 500),
                                                  np.full(500, 2.0)]).astype(np.float32))
    low, high = observation_bounds(small(obs_norm="box"), space, states)
    assert low[0] == 0 and high[0] == 10 and np.isinf(low[1:]).all()
    low, high = observation_bounds(small(obs_norm="demos"), space, states)
    assert (low[0], high[0]) == (0.0, 10.0)  # a bounded dimension keeps its box
    from moirl_lite.nets import ObsScaler

    scaled = ObsScaler(low, high)(torch.as_tensor(states.obs)).numpy()
    assert np.allclose(scaled[:, 1].mean(), 0, atol=1e-4) and np.isclose(scaled[:, 1].std(), 1, atol=1e-3)
    assert np.all(np.isfinite(scaled[:, 2]))  # a constant dimension is centred, not divided by zero
    with pytest.raises(ValueError, match="pass demos"):
        observation_bounds(small(obs_norm="demos"), space, None)
    with pytest.raises(ValueError, match="obs_norm"):
        small(obs_norm="running")


def test_a_standardized_actor_survives_save_and_load(tmp_path):
    from types import SimpleNamespace

    import gymnasium as gym

    from moirl_lite.nets import load_actor, save_actor
    from moirl_lite.train import build_agent

    obs_space = gym.spaces.Box(-np.inf, np.inf, (3,))
    act_space = gym.spaces.Box(-1.0, 1.0, (2,))
    states = SimpleNamespace(obs=np.random.default_rng(1).normal(5, 9, (200, 3)).astype(np.float32))
    agent = build_agent(small(obs_norm="demos"), obs_space, act_space, states)
    assert not torch.allclose(agent.actor.scale.halfwidth, torch.ones(3))
    meta = {"obs_dim": 3, "act_dim": 2, "pref_dim": 2, "hidden": [16, 16],
            "obs_low": obs_space.low.tolist(), "obs_high": obs_space.high.tolist()}
    save_actor(agent.actor, tmp_path / "a.pt", meta)
    loaded, _ = load_actor(tmp_path / "a.pt")
    obs, w = torch.as_tensor(states.obs[:20]), torch.tensor([[0.9, 0.1]]).expand(20, -1)
    assert torch.equal(loaded.mode(obs, w), agent.actor.mode(obs, w))  # the statistics travel in the weights


def weights(actor):
    return torch.cat([p.detach().flatten() for p in actor.parameters()])


def test_the_averaged_actor_is_what_evaluations_play_and_training_never_sees(demos, tmp_path):
    """actor_average = τ evaluates and keeps ā ← (1 − τ)ā + τθ. τ = 1 is the trained actor itself, evaluation for
    evaluation; a smaller τ changes what is evaluated, kept and returned, not what is trained; resumed, it ends
    with the same average."""
    plain = train(small(), demos, progress=False)
    assert plain.actor is plain.agent.actor
    one = train(small(actor_average=1.0), demos, progress=False)
    assert one.history == plain.history and torch.equal(weights(one.actor), weights(plain.actor))
    cfg, mean = small(actor_average=0.02), lambda row: float(np.mean(row["scalar_return"]))
    slow = train(cfg, demos, progress=False, score=mean)
    assert slow.losses == plain.losses and torch.equal(params(slow.agent), params(plain.agent))
    assert not torch.equal(weights(slow.actor), params(slow.agent))
    last = next(c["actor"] for c in slow.shortlist if c["step"] == cfg.steps)  # the last evaluation played ā
    assert all(torch.equal(last[k], v) for k, v in slow.actor.state_dict().items())
    train(cfg, demos, run_dir=tmp_path, progress=False, stop_after=370)  # "killed" after 370 steps
    resumed = train(cfg, demos, run_dir=tmp_path, progress=False)
    assert resumed.resumed_from is not None and resumed.history == slow.history
    assert torch.equal(weights(resumed.actor), weights(slow.actor))
    with pytest.raises(ValueError, match="actor_average must be >= 0 and <= 1"):
        small(actor_average=1.5)


def test_evaluate_trained_keeps_the_trained_actors_track_beside_the_averaged_one(demos, tmp_path):
    """One training, two tracks: the averaged run's evaluations as before, and the trained actor's as the plain
    run's, history and shortlist alike; both survive an interruption."""
    mean = lambda row: float(np.mean(row["scalar_return"]))
    plain = train(small(), demos, progress=False, score=mean)
    cfg = small(actor_average=0.02, evaluate_trained=True)
    both = train(cfg, demos, progress=False, score=mean)
    averaged = train(small(actor_average=0.02), demos, progress=False, score=mean)
    assert both.history == averaged.history and both.trained.history == plain.history
    assert both.trained.actor is both.agent.actor and both.trained.best_step == plain.best_step
    assert [c["step"] for c in both.trained.shortlist] == [c["step"] for c in plain.shortlist]
    assert all(torch.equal(both.trained.best_actor[k], v) for k, v in plain.best_actor.items())
    train(cfg, demos, run_dir=tmp_path, progress=False, stop_after=370, score=mean)
    resumed = train(cfg, demos, run_dir=tmp_path, progress=False, score=mean)
    assert resumed.trained.history == plain.history and resumed.history == averaged.history
    with pytest.raises(ValueError, match="evaluate_trained evaluates the trained actor beside its moving average"):
        small(evaluate_trained=True)


def test_a_checkpoint_from_before_a_setting_existed_still_resumes(demos, tmp_path):
    import json

    train(small(steps=400), demos, run_dir=tmp_path, progress=False)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    written = json.loads(state["config"])
    del written["obs_norm"]  # as every checkpoint written before obs_norm was added
    state["config"] = json.dumps(written, sort_keys=True)
    torch.save(state, tmp_path / "checkpoint.pt")
    assert train(small(steps=800), demos, run_dir=tmp_path, progress=False).resumed_from == 400
    with pytest.raises(ValueError, match="different configuration"):
        train(small(steps=1200, obs_norm="demos"), demos, run_dir=tmp_path, progress=False)


@pytest.fixture
def rollout_starts(monkeypatch):
    """The reset seeds of every evaluation rollout, one range per call, as the run makes them."""
    from moirl_lite import evaluate as ev

    starts, original = [], ev.rollout

    def spy(policy, env_id, preference, episodes=10, seed=0, **kw):
        starts.append(range(seed, seed + episodes))
        return original(policy, env_id, preference, episodes, seed, **kw)

    monkeypatch.setattr(ev, "rollout", spy)
    return starts


def test_the_best_network_is_tested_on_episodes_that_did_not_choose_it(demos, rollout_starts):
    from moirl_lite.experiment import TEST_SEED, learn_from_demos

    starts = rollout_starts
    _, out = learn_from_demos(small(steps=400), demos, progress=False, sweep=False, test_episodes=4)
    tested = [r for r in starts if r.start == TEST_SEED]
    assert len(tested) == len(PREFS) and all(len(r) == 4 for r in tested)
    chose = {s for r in starts if r.start != TEST_SEED for s in r}
    assert chose and not chose & set(range(TEST_SEED, TEST_SEED + 4))
    assert out["test"]["episodes"] == 4 and out["test"]["step"] == out["best"]["step"]
    assert len(out["test"]["normalized_return"]) == len(PREFS)


def mean_scalar(row):  # a score for the periodic evaluations of a known order
    return float(np.mean(row["scalar_return"]))


def test_the_shortlist_keeps_the_five_best_evaluations_best_first(demos):
    from moirl_lite.train import SHORTLIST

    result = train(small(steps=2400, eval_every=200), demos, progress=False, score=mean_scalar)
    scores = [mean_scalar(row) for row in result.history]
    order = sorted(range(len(scores)), key=lambda i: -scores[i])[:SHORTLIST]  # stable: ties keep the earlier
    assert len(result.history) == 12 and len(result.shortlist) == SHORTLIST
    assert [c["step"] for c in result.shortlist] == [result.history[i]["step"] for i in order]
    assert [c["score"] for c in result.shortlist] == [scores[i] for i in order]
    assert result.best_step == result.shortlist[0]["step"] and result.best_actor is result.shortlist[0]["actor"]


def test_select_network_keeps_the_candidate_with_the_best_validation_score(demos):
    from moirl_lite.experiment import VALIDATION_SEED, best_network, select_network

    result = train(small(steps=2400, eval_every=200), demos, progress=False, score=mean_scalar)
    told = iter([0.2, 0.9, 0.9, 0.1, 0.5])  # the second candidate, and not the third that only equals it
    calls = []

    def validation(actor, episodes, seed):
        calls.append((episodes, seed))
        return next(told)

    chosen, selection = select_network(result, validation, episodes=7)
    second = result.shortlist[1]
    assert calls == [(7, VALIDATION_SEED)] * 5
    assert chosen.best_step == second["step"] == selection["chosen_step"]
    assert [c["validation"] for c in selection["candidates"]] == [0.2, 0.9, 0.9, 0.1, 0.5]
    assert [c["periodic"] for c in selection["candidates"]] == [c["score"] for c in result.shortlist]
    picked = best_network(chosen).state_dict()
    assert all(torch.equal(picked[k], v) for k, v in second["actor"].items())
    assert result.best_step == result.shortlist[0]["step"]  # the run's own result is left as it was


def test_validation_episodes_choose_the_network_without_changing_training(demos, rollout_starts):
    from moirl_lite.experiment import TEST_SEED, VALIDATION_SEED, learn_from_demos

    starts = rollout_starts
    cfg = small(steps=2400, eval_every=200)
    plain, out_plain = learn_from_demos(cfg, demos, progress=False, sweep=False, test_episodes=2)
    assert "selection" not in out_plain and not [r for r in starts if r.start == VALIDATION_SEED]
    chosen, out = learn_from_demos(replace(cfg, select_episodes=3), demos, progress=False, sweep=False,
                                   test_episodes=2)
    assert out["history"] == out_plain["history"]  # selection happens after training, on its own episodes
    assert torch.equal(params(chosen.agent), params(plain.agent))
    validated = [r for r in starts if r.start == VALIDATION_SEED]
    assert len(validated) == 5 * len(PREFS) and all(len(r) == 3 for r in validated)
    rows = out["selection"]["candidates"]
    best = max(rows, key=lambda r: r["validation"])
    assert out["selection"]["chosen_step"] == best["step"] == out["best"]["step"] == out["test"]["step"]
    assert not set(range(VALIDATION_SEED, VALIDATION_SEED + 3)) & set(range(TEST_SEED, TEST_SEED + 2))
    assert out["selection"]["periodic_best_test"] == out_plain["test"]["normalized_return"]  # the other rule


def test_a_checkpoint_resumes_whatever_the_selection_setting_and_from_before_the_shortlist(demos, tmp_path):
    train(small(steps=400), demos, run_dir=tmp_path, progress=False, score=mean_scalar)
    resumed = train(small(steps=800, select_episodes=4), demos, run_dir=tmp_path, progress=False,
                    score=mean_scalar)
    assert resumed.resumed_from == 400  # select_episodes only chooses among the finished run's networks
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    best = state.pop("shortlist")[0]  # as a checkpoint written before the shortlist was kept
    state.update(best_step=best["step"], best_score=best["score"], best_actor=best["actor"])
    torch.save(state, tmp_path / "checkpoint.pt")
    again = train(small(steps=1200), demos, run_dir=tmp_path, progress=False, score=mean_scalar)
    assert again.resumed_from == 800  # the old checkpoint's one network, then the two evaluations after it
    assert sorted(c["step"] for c in again.shortlist) == sorted([best["step"], 900, 1200])
