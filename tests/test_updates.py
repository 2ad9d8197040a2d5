"""Known answers for every learning update (SAC, IQ/MOIQ, BC), the replay buffer and the scoring pipeline.

Each update is run on a tiny fixed batch and compared with the same quantities written out by hand from the
paper's equations (SAC: Haarnoja et al. 2018; MOIQ: Eq. 8 and 9); each actor is also run against a frozen
critic that pays for one action, and must move towards it. Chapters 4 and 6 teach these updates.
"""

import copy

import numpy as np
import pytest
import torch
from torch import nn

from moirl_lite.agents import BC, MOIQ, SAC, Batch
from moirl_lite.agents.buffer import ReplayBuffer
from moirl_lite.train import sample_balanced

PREFS = [[0.7, 0.3], [0.2, 0.8]]


def tiny_batch(rows=6, obs_dim=3, act_dim=2, seed=0, done=(1, 4)) -> Batch:
    g = torch.Generator().manual_seed(seed)
    d = torch.zeros(rows)
    d[list(done)] = 1.0
    return Batch(torch.randn(rows, obs_dim, generator=g), torch.rand(rows, act_dim, generator=g) * 1.8 - 0.9,
                 torch.randn(rows, 2, generator=g), torch.randn(rows, obs_dim, generator=g), d,
                 torch.arange(rows) % len(PREFS))


def params(module: nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_mlp_is_the_sequential_it_stores_and_its_copy_owns_its_weights():
    """nets.MLP computes what nn.Sequential of its own layers computes, bit for bit, under the same state_dict
    keys (saved actors load either way); a deepcopy (SAC's and MOIQ's target critics) runs on its own weights."""
    from moirl_lite.nets import MLP

    torch.manual_seed(0)
    net, x = MLP(5, 3, (8, 8)), torch.randn(4, 5)
    plain = nn.Sequential(*net)
    assert torch.equal(net(x.clone()), plain(x.clone()))
    assert list(net.state_dict()) == list(plain.state_dict()) == ["0.weight", "0.bias", "2.weight", "2.bias",
                                                                  "4.weight", "4.bias"]
    copied = copy.deepcopy(net)
    with torch.no_grad():
        copied[4].bias += 1.0
    torch.testing.assert_close(copied(x.clone()), net(x.clone()) + 1.0)
    assert torch.equal(net(x.clone()), plain(x.clone()))  # the original's weights did not move


def sac_before_its_update(**kw):
    """A small seeded SAC, its copy to compute the update by hand from, a batch and each row's ω."""
    torch.manual_seed(0)
    sac = SAC(3, 2, PREFS, hidden=(8,), gamma=0.9, tau=0.3, alpha=0.5, **kw)
    b = tiny_batch()
    return sac, copy.deepcopy(sac), b, torch.tensor(PREFS)[b.pref]


def test_sac_update_equals_its_equations_by_hand():
    """y = r + γ(1 − done)(Q̄_k*(s′,ã′) − α log π(ã′|s′)), k* the head with the smaller ωᵀQ̄; critic loss
    Σ_d (Q − y)², mean over rows; actor loss α log π(ã|s) − min_k ωᵀQ_k(s,ã) with the updated critic;
    target ← lerp(target, critic, τ)."""
    sac, before, b, w = sac_before_its_update()
    torch.manual_seed(1)
    with torch.no_grad():
        a2, logp2 = before.actor.sample(b.next_obs, w)
        q2 = before.critic_target(b.next_obs, a2, w)  # (2, B, d)
        smaller = torch.where(((q2[0] * w).sum(-1) <= (q2[1] * w).sum(-1))[:, None], q2[0], q2[1])
        y = b.reward + 0.9 * (1 - b.done)[:, None] * (smaller - 0.5 * logp2[:, None])
        critic_loss = ((before.critic(b.obs, b.act, w) - y) ** 2).sum(-1).mean()
        a, logp = before.actor.sample(b.obs, w)
    torch.manual_seed(1)
    info = sac.update(b)
    assert info["critic_loss"] == pytest.approx(float(critic_loss), rel=1e-5)
    with torch.no_grad():
        q = (sac.critic(b.obs, a, w) * w).sum(-1).min(0).values
    assert info["actor_loss"] == pytest.approx(float((0.5 * logp - q).mean()), rel=1e-5)
    for t_old, t_new, c_new in zip(params(before.critic_target), params(sac.critic_target), params(sac.critic)):
        torch.testing.assert_close(t_new, torch.lerp(t_old, c_new, 0.3))


def test_scalar_critic_learns_the_scalar_backup_of_the_preferences_reward():
    """scalar_critic: one output per head, y = ωᵀr + γ(1 − done)(Q̄_k*(s′,ã′) − α log π(ã′|s′)) with k* the
    smaller head, and the actor minimizes α log π − min_k Q_k: single-objective SAC on ωᵀr."""
    sac, before, b, w = sac_before_its_update(scalar_critic=True)
    torch.manual_seed(1)
    with torch.no_grad():
        a2, logp2 = before.actor.sample(b.next_obs, w)
        q2 = before.critic_target(b.next_obs, a2, w)[..., 0]  # (2, B)
        y = (b.reward * w).sum(-1) + 0.9 * (1 - b.done) * (q2.min(0).values - 0.5 * logp2)
        critic_loss = ((before.critic(b.obs, b.act, w)[..., 0] - y) ** 2).mean()
        a, logp = before.actor.sample(b.obs, w)
    torch.manual_seed(1)
    info = sac.update(b)
    assert sac.critic(b.obs, b.act, w).shape == (2, len(b.pref), 1)
    assert info["critic_loss"] == pytest.approx(float(critic_loss), rel=1e-5)
    with torch.no_grad():
        q = sac.critic(b.obs, a, w)[..., 0].min(0).values
    assert info["actor_loss"] == pytest.approx(float((0.5 * logp - q).mean()), rel=1e-5)


def test_with_one_objective_the_scalar_and_vector_critics_are_one_sac():
    """d = 1, ω = [1]: ωᵀQ is Q, so both critics take the same steps from the same initial weights."""
    b = tiny_batch()
    batch = Batch(b.obs, b.act, b.reward[:, :1], b.next_obs, b.done, torch.zeros_like(b.pref))
    agents = []
    for scalar in (False, True):
        torch.manual_seed(0)
        agents.append(SAC(3, 2, [[1.0]], hidden=(8,), scalar_critic=scalar))
        for _ in range(3):
            agents[-1].update(batch)
    for a, b in zip(params(agents[0].critic), params(agents[1].critic)):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    for a, b in zip(params(agents[0].actor), params(agents[1].actor)):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_sac_update_does_only_the_arithmetic_it_needs():
    """FLOPs of one SAC update, counted by torch, equal the count by hand: no product beyond those the
    equations need (the actor step takes no critic weight gradients; the first layers' inputs need none).
    Chapter 0's profile (benchmarks/bench_profile.py) reads the same count."""
    from torch.utils.flop_counter import FlopCounterMode

    obs, act, d, h, rows = 5, 2, 2, 16, 32
    layer = lambda n_in, n_out: 2 * n_in * n_out  # FLOPs per row of one linear layer
    actor = layer(obs + d, h) + layer(h, h) + layer(h, 2 * act)  # a forward pass; its weight gradients cost as much
    head = layer(obs + act + d, h) + layer(h, h) + layer(h, d)
    back = lambda n_out: layer(h, h) + layer(h, n_out)  # the gradients of layers 2 and 3's inputs
    target = actor + 2 * head  # ã′ ~ π(·|s′) and both target heads, no gradients
    critic_step = 2 * (head + head + back(d))  # both heads: forward, weight gradients, inner input gradients
    # ∂Q/∂ã through both frozen heads down to their input ã, then π's weight gradients and inner input gradients
    actor_step = actor + 2 * (head + back(d) + layer(obs + act + d, h)) + actor + back(2 * act)
    sac = SAC(obs, act, PREFS[:1], hidden=(h, h))
    batch = tiny_batch(rows, obs, act, done=())
    batch.pref.zero_()
    with FlopCounterMode(display=False) as flops:
        sac.update(batch)
    assert flops.get_total_flops() == rows * (target + critic_step + actor_step)


def test_moiq_losses_equal_eq_8_and_9_by_hand():
    """One preference, no absorbing state, the 'value' variant: r = Q(s,a) − γ(1 − done)V̄(s′), and
    −Eq. 8 = −E_expert[ωᵀr] + E_μ[ωᵀ(V(s) − γ(1 − done)V̄(s′))] + 1/(4α_reg)·E_μ[(ωᵀr)²]; Eq. 9's actor loss is
    E_μ[α log π(ã|s) − ωᵀQ(s,ã)]."""
    torch.manual_seed(0)
    iq = MOIQ(3, 2, PREFS[:1], beta=0.0, hidden=(8,), gamma=0.9, alpha=0.1, reg_alpha=0.5)
    expert, policy = tiny_batch(4, seed=1, done=(2,)), tiny_batch(4, seed=2, done=(0,))
    expert.pref[:] = 0
    policy.pref[:] = 0
    both = Batch.cat(expert, policy)
    w = torch.tensor(PREFS[0])
    torch.manual_seed(3)
    with torch.no_grad():
        a_next, logp_next = iq.actor.sample(torch.cat([both.next_obs, both.obs]), w.expand(16, 2))
        v_next = iq.critic_target(both.next_obs, a_next[:8], w.expand(8, 2))[0] - 0.1 * logp_next[:8, None]
        bootstrap = 0.9 * (1 - both.done)[:, None] * v_next
        q = iq.critic(both.obs, both.act, w.expand(8, 2))[0]
        v = iq.critic(both.obs, a_next[8:], w.expand(8, 2))[0] - 0.1 * logp_next[8:, None]
        r = ((q - bootstrap) * w).sum(-1)
        expected = -r[:4].mean() + ((v - bootstrap) * w).sum(-1).mean() + 0.5 * (r**2).mean()
    torch.manual_seed(3)
    loss, parts = iq.critic_loss(expert, policy)
    assert float(loss.detach()) == pytest.approx(float(expected), rel=1e-5)
    assert parts["expert_reward"] == pytest.approx(float(r[:4].mean()), rel=1e-5)
    torch.manual_seed(4)
    with torch.no_grad():
        a, logp = iq.actor.sample(both.obs, w.expand(8, 2))
        actor = (0.1 * logp - (iq.critic(both.obs, a, w.expand(8, 2))[0] * w).sum(-1)).mean()
    torch.manual_seed(4)
    assert float(iq.actor_loss(both)) == pytest.approx(float(actor), rel=1e-5)


def test_bc_loss_is_the_squared_error_of_the_mean_action():
    torch.manual_seed(0)
    bc = BC(3, 2, PREFS, hidden=(8,))
    b = tiny_batch()
    with torch.no_grad():
        expected = ((torch.tanh(bc.actor._dist(b.obs, torch.tensor(PREFS)[b.pref])[0]) - b.act) ** 2).sum(-1).mean()
    assert bc.update(b)["bc_loss"] == pytest.approx(float(expected), rel=1e-6)


class PaysForOneAction(nn.Module):
    """A frozen critic Q(s, a, ω) = −‖a − a*‖² on every objective (and every head): the best action is a*."""

    def __init__(self, target, heads: int, d: int = 2):
        super().__init__()
        self.target, self.heads, self.d = torch.as_tensor(target), heads, d
        self.unused = nn.Parameter(torch.zeros(()))  # optimizers and Polyak averaging need a parameter

    def forward(self, obs, act, pref):
        q = -((act - self.target) ** 2).sum(-1, keepdim=True).expand(-1, self.d) + 0 * self.unused
        return q.expand(self.heads, -1, -1)


TARGET = [0.6, -0.4]


def _distance_of_mean_action(actor, batch) -> float:
    with torch.no_grad():
        a = actor.mode(batch.obs, torch.tensor(PREFS)[batch.pref])
    return float(((a - torch.tensor(TARGET)) ** 2).sum(-1).mean())


@pytest.mark.parametrize("algo", ["sac", "moiq"])
def test_each_actor_moves_towards_the_action_its_critic_pays_for(algo):
    torch.manual_seed(0)
    b = tiny_batch(32, done=())
    if algo == "sac":
        agent = SAC(3, 2, PREFS, hidden=(16,), lr=1e-2, alpha=1e-3, learn_alpha=False)
        agent.critic = agent.critic_target = PaysForOneAction(TARGET, heads=2)
        agent.critic_opt = torch.optim.SGD(agent.critic.parameters(), lr=0.0)
        step = lambda: agent.update(b)
    else:
        agent = MOIQ(3, 2, PREFS, beta=0.0, hidden=(16,), actor_lr=1e-2, alpha=1e-3)
        agent.critic = PaysForOneAction(TARGET, heads=1)
        step = lambda: (agent.actor_opt.zero_grad(), agent.actor_loss(b).backward(), agent.actor_opt.step())
    start = _distance_of_mean_action(agent.actor, b)
    for _ in range(60):
        step()
    assert _distance_of_mean_action(agent.actor, b) < 0.25 * start


def test_buffer_never_draws_an_unwritten_row_and_draws_every_row_after_wrapping():
    buf = ReplayBuffer(100, 1, 1, 2)
    for i in range(10):
        buf.add([i + 1.0], [0.0], [0.0, 0.0], [0.0], False, 0)
    g = torch.Generator().manual_seed(0)
    drawn = buf.sample(2000, g).obs.flatten()
    assert drawn.min() >= 1 and drawn.max() <= 10 and len(drawn.unique()) == 10  # rows 10..99 were never written
    for i in range(10, 150):  # 150 rows into 100 places: rows 50..149 remain
        buf.add([i + 1.0], [0.0], [0.0, 0.0], [0.0], i % 7 == 0, i % 3)
    drawn = buf.sample(20000, g).obs.flatten()
    assert buf.size == 100 and set(drawn.unique().tolist()) == set(range(51, 151))


def test_balanced_sampling_gives_each_preference_its_share():
    pref = torch.tensor([0] * 90 + [1] * 9 + [2] * 1)  # an imbalanced source
    source = Batch(torch.arange(100.0)[:, None], torch.zeros(100, 1), torch.zeros(100, 2), torch.zeros(100, 1),
                   torch.zeros(100), pref)
    batch = sample_balanced(source, 30, 3, torch.Generator().manual_seed(0))
    assert torch.bincount(batch.pref, minlength=3).tolist() == [10, 10, 10]
    assert torch.equal(pref[batch.obs.flatten().long()], batch.pref)  # each row is its own source row
    assert torch.bincount(sample_balanced(source, 31, 3, torch.Generator()).pref).tolist() == [11, 10, 10]


# ----------------------------------------------------------------------------------------------------------
# Scoring: scripted policies on continuous DST whose vector returns are known by hand (Chapter 4)

def down(obs, pref):  # one step from (0.5, 0.5) to depth 1.499: the 0.7 treasure at (1, 0), one step
    return np.array([0.0, 0.999], dtype=np.float32)


def right(obs, pref):  # along the surface, which has no treasure: truncated after 100 steps
    return np.array([0.999, 0.0], dtype=np.float32)


def test_rollout_and_summary_of_scripted_policies_are_known():
    from moirl_lite.envs.continuous_dst import ENV_ID
    from moirl_lite.evaluate import evaluate, rollout, summarize

    r = rollout(down, ENV_ID, [0.3, 0.7], episodes=2)
    np.testing.assert_allclose(r.vector_returns, [[0.7, -1.0]] * 2)
    np.testing.assert_allclose(r.scalar_returns, [0.3 * 0.7 - 0.7] * 2)  # ωᵀR, not the sum of R
    assert r.lengths.tolist() == [1, 1]
    s = summarize(evaluate(right, ENV_ID, [[1.0, 0.0], [0.25, 0.75]], episodes=1))
    assert s["vector_return"] == [[0.0, -100.0]] * 2 and s["length"] == [100.0, 100.0]
    assert s["scalar_return"] == pytest.approx([0.0, -75.0])


def test_expert_random_and_normalized_scores_are_known():
    from moirl_lite.demos import collect_demonstrations
    from moirl_lite.envs.continuous_dst import ENV_ID
    from moirl_lite.envs.preference import make_env
    from moirl_lite.evaluate import evaluate, normalized_scores, random_policy
    from moirl_lite.experiment import expert_scores, random_scores

    demos = collect_demonstrations(down, ENV_ID, [0.5, 0.5], episodes=3)
    assert expert_scores(demos, [[0.5, 0.5]]) == pytest.approx([0.5 * 0.7 - 0.5])
    # random actions ignore ω: episodes played under each ω itself score what one set scalarized by ω does
    W = [[1, 0], [0, 1], [0.5, 0.5]]
    played = [evaluate(random_policy(make_env(ENV_ID).action_space), ENV_ID, [w], 20, seed=0)[0] for w in W]
    treasure, time, half = (r.scalar_returns.mean() for r in played)
    assert time <= -1 and treasure >= 0 and half == pytest.approx((treasure + time) / 2)
    assert random_scores(ENV_ID, W, episodes=20) == pytest.approx([treasure, time, half])
    assert random_scores(ENV_ID, W[1:], episodes=20) == pytest.approx([time, half])  # the cached mean, rescaled
    np.testing.assert_allclose(normalized_scores([5.0, -1.0], [-10.0, -3.0], [10.0, 1.0]), [0.75, 0.5])


def test_collect_marks_the_time_limit_as_truncation_and_a_treasure_as_termination():
    from moirl_lite.demos import collect_demonstrations
    from moirl_lite.envs.continuous_dst import ENV_ID

    cut = collect_demonstrations(right, ENV_ID, [0.5, 0.5], episodes=1)
    assert cut.lengths.tolist() == [100] and not cut.terminated.any() and cut.truncated[-1] and cut.truncated.sum() == 1
    ends = collect_demonstrations(down, ENV_ID, [0.5, 0.5], episodes=2)
    assert ends.terminated.tolist() == [True, True] and not ends.truncated.any()


def test_3d_hypervolume_with_the_reference_inside_the_cloud_matches_pymoo():
    from pymoo.indicators.hv import HV

    from moirl_lite.metrics import hypervolume

    rng = np.random.default_rng(0)
    points = rng.uniform(0, 1, size=(40, 3))
    ref = np.array([0.4, 0.5, 0.3])  # many points do not dominate it in every objective
    inside = np.all(points > ref, axis=1)
    assert 0 < inside.sum() < len(points)
    expected = HV(ref_point=-ref)(-points[inside])  # pymoo minimizes
    assert hypervolume(points, ref) == pytest.approx(expected, rel=1e-9)


def test_posterior_objective_and_trajectory_posterior_by_hand():
    """Eq. 10 on a batch is the mean log-softmax of the true labels (plus Eq. 7's constant 2 ln n), and a
    trajectory's log-posterior is the sum of its windows' log-probabilities (Chapter 5)."""
    from moirl_lite.agents.posterior import PosteriorNet, posterior_objective, predict_trajectories

    logits, labels = torch.tensor([[2.0, 0.0, -1.0], [0.5, 0.5, 3.0]]), torch.tensor([0, 1])
    by_hand = (torch.log_softmax(logits, -1)[[0, 1], [0, 1]]).mean() + 2 * np.log(3)
    assert float(posterior_objective(logits, labels)) == pytest.approx(float(by_hand))
    assert float(posterior_objective(logits, labels, prior_entropy=False)) == pytest.approx(float(by_hand) - 2 * np.log(3))

    torch.manual_seed(0)
    net = PosteriorNet(2, 1, 3, (8,), [0, 0], [1, 1])
    obs, act = np.random.default_rng(0).uniform(size=(7, 2)), np.random.default_rng(1).uniform(-1, 1, size=(7, 1))
    lengths = [5, 2]  # windows of 2 steps: [0, 2), [2, 4), [4, 5) of the first, [0, 2) of the second

    def window_logp(rows):
        o, a = torch.as_tensor(obs[rows], dtype=torch.float32)[None], torch.as_tensor(act[rows], dtype=torch.float32)[None]
        with torch.no_grad():
            return torch.log_softmax(net(o, a, torch.ones(1, len(rows), dtype=torch.bool)), -1)[0].numpy()

    expected = np.stack([window_logp([0, 1]) + window_logp([2, 3]) + window_logp([4]), window_logp([5, 6])])
    np.testing.assert_allclose(predict_trajectories(net, obs, act, lengths, window=2), expected, rtol=1e-5, atol=1e-6)
