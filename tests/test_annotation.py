"""Annotation regimes, the posterior network and the disentanglement metrics (groundwork for Chapter 5)."""

import numpy as np
import pytest
import torch

from moirl_lite import annotation
from moirl_lite.agents.posterior import (
    PosteriorNet,
    pack_windows,
    posterior_objective,
    predict_trajectories,
    trajectory_windows,
)
from moirl_lite.config import project_root
from moirl_lite.demos import Demonstrations
from moirl_lite.metrics import average_entropy, confusion_matrix, nmi

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]


@pytest.fixture(scope="module")
def demos():
    return Demonstrations.load(project_root() / "data/dst/demos.npz")


def test_nmi_and_ent_hand_computed():
    true = [0, 0, 1, 1]
    assert nmi(true, [1, 1, 0, 0]) == pytest.approx(1.0)  # perfect up to relabelling
    assert average_entropy(true, [1, 1, 0, 0]) == pytest.approx(0.0)
    assert nmi(true, [0, 1, 0, 1]) == pytest.approx(0.0, abs=1e-12)  # independent
    assert average_entropy(true, [0, 1, 0, 1]) == pytest.approx(np.log(2))
    # one mistake in six: C = [[2, 1], [0, 3]] (rows: true, columns: predicted)
    true, pred = [0, 0, 0, 1, 1, 1], [0, 0, 1, 1, 1, 1]
    np.testing.assert_array_equal(confusion_matrix(true, pred), [[2, 1], [0, 3]])
    h = lambda *p: -sum(x * np.log(x) for x in p if x > 0)
    given_pref = (h(2 / 3, 1 / 3) + h(1.0)) / 2
    given_class = (h(1.0) + h(1 / 4, 3 / 4)) / 2
    assert average_entropy(true, pred) == pytest.approx((given_pref + given_class) / 2)
    # NMI = I / mean(H(true), H(pred)) with natural logs
    p_joint = np.array([[2, 1], [0, 3]]) / 6
    pt, pp = p_joint.sum(1), p_joint.sum(0)
    mi = sum(p_joint[i, j] * np.log(p_joint[i, j] / (pt[i] * pp[j])) for i in range(2) for j in range(2) if p_joint[i, j])
    assert nmi(true, pred) == pytest.approx(mi / ((h(*pt) + h(*pp)) / 2))


def test_regimes_keep_whole_trajectories_and_count_labels(demos):
    low = annotation.subsample(demos, per_preference=10, labeled=1, seed=3)
    assert low.n_episodes == 30 and low.annotated.sum() == 3
    for w in PREFS:
        mine = np.all(np.isclose(low.preference, w), axis=1)
        assert mine.sum() == 10 and low.annotated[mine].sum() == 1
    # no trajectory lost or duplicated: the multiset of (preference, return, length) is unchanged
    key = lambda d: sorted(zip(map(tuple, d.preference), map(tuple, d.vector_returns().round(4)), d.lengths))
    assert key(low) == key(demos)
    few = annotation.subsample(demos, per_preference=4, labeled=2)
    assert few.n_episodes == 12 and few.annotated.sum() == 6
    with pytest.raises(ValueError, match="has 10 trajectories; 100 were asked"):
        annotation.subsample(demos, per_preference=100)
    full = annotation.full(few)
    assert full.annotated.all() and np.array_equal(full.label, full.preference)


def test_noisy_labels_only_change_annotated_trajectories(demos):
    low = annotation.subsample(demos, 10, 1)
    bad = annotation.noisy(low)
    changed = ~np.all(np.isclose(bad.label, bad.preference), axis=1)
    np.testing.assert_array_equal(changed, low.annotated)
    wrong = {tuple(p): tuple(l) for p, l in zip(bad.preference[changed].round(3), bad.label[changed].round(3))}
    assert wrong == {(0.9, 0.1): (0.8, 0.2), (0.5, 0.5): (0.4, 0.6), (0.1, 0.9): (0.2, 0.8)}
    np.testing.assert_array_equal(bad.obs, low.obs)


def test_imbalanced_counts(demos):
    d = annotation.imbalanced(demos, (2, 5, 10))
    counts = [int(np.all(np.isclose(d.preference, w), axis=1).sum()) for w in PREFS]
    assert counts == [2, 5, 10] and d.annotated.sum() == 3
    with pytest.raises(ValueError, match="4 counts for 3 preferences"):
        annotation.imbalanced(demos, (2, 5, 10, 1))


def test_windows_cover_each_step_once():
    lengths = [1, 10, 23]
    for window in (None, 10, 4):
        w = trajectory_windows(lengths, window)
        for ep, n in enumerate(lengths):
            mine = w[w[:, 0] == ep]
            covered = np.concatenate([np.arange(s, e) for _, s, e in mine])
            np.testing.assert_array_equal(np.sort(covered), np.arange(n))
            assert (mine[:, 2] - mine[:, 1]).max() <= (n if window is None else window)
    assert len(trajectory_windows([23], 10)) == 3


def test_padding_does_not_change_the_prediction(demos):
    torch.manual_seed(0)
    net = PosteriorNet(2, 2, 3, hidden=(16, 16), obs_low=[0, 0], obs_high=[11, 11])
    windows = trajectory_windows(demos.lengths, None)
    o, a, m = pack_windows(demos.obs, demos.act, demos.starts, windows)
    padded = net(o, a, m)
    for k in (0, 12, 25):  # each window alone, without padding
        n = int(m[k].sum())
        alone = net(o[k : k + 1, :n], a[k : k + 1, :n], m[k : k + 1, :n])
        torch.testing.assert_close(padded[k : k + 1], alone, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("window", [None, 10])
def test_posterior_learns_the_three_experts(demos, window):
    torch.manual_seed(0)
    labels_ep = demos.preference_index(PREFS, "preference")
    windows = trajectory_windows(demos.lengths, window)
    o, a, m = pack_windows(demos.obs, demos.act, demos.starts, windows)
    y = torch.as_tensor(labels_ep[windows[:, 0]])
    net = PosteriorNet(2, 2, 3, hidden=(64, 64), obs_low=[0, 0], obs_high=[11, 11])
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    start = float(posterior_objective(net(o, a, m), y).detach())
    for _ in range(300):
        loss = -posterior_objective(net(o, a, m), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(posterior_objective(net(o, a, m), y).detach()) > start
    pred = predict_trajectories(net, demos.obs, demos.act, demos.lengths, window).argmax(1)
    assert nmi(labels_ep, pred) == pytest.approx(1.0) and average_entropy(labels_ep, pred) == pytest.approx(0.0)
    # the value is Eq. 7's: log-likelihood plus 2 ln 3; a uniform guess scores exactly 2 ln 3 − ln 3
    uniform = torch.zeros(5, 3)
    assert float(posterior_objective(uniform, torch.zeros(5, dtype=torch.long))) == pytest.approx(np.log(3))


def test_exercise_checks_for_chapter_5():
    from moirl_lite import exercises

    def nmi_by_hand(C):
        P = C / C.sum()
        pt, pp = P.sum(1), P.sum(0)
        nz = P > 0
        mi = np.sum(P[nz] * np.log(P[nz] / np.outer(pt, pp)[nz]))
        h = lambda p: -np.sum(p[p > 0] * np.log(p[p > 0]))
        return mi / ((h(pt) + h(pp)) / 2)

    exercises.check_nmi_from_confusion(nmi_by_hand)
    def max_normalized(C):  # normalizing by the larger entropy is another NMI, not the default one
        P = C / C.sum()
        pt, pp = P.sum(1), P.sum(0)
        h = lambda p: -np.sum(p[p > 0] * np.log(p[p > 0]))
        return nmi_by_hand(C) * ((h(pt) + h(pp)) / 2) / max(h(pt), h(pp))

    with pytest.raises(AssertionError):
        exercises.check_nmi_from_confusion(max_normalized)

    def windows(lengths, window):
        return [(ep, s, min(s + (window or n), n)) for ep, n in enumerate(lengths) for s in range(0, n, window or n)]

    exercises.check_trajectory_windows(windows)
    with pytest.raises(AssertionError):  # dropping the short last window loses steps
        exercises.check_trajectory_windows(
            lambda lengths, w: [(ep, s, s + (w or n)) for ep, n in enumerate(lengths)
                                for s in range(0, n - (w or n) + 1, w or n)])


@pytest.mark.parametrize("window", [None, 10])
def test_annotator_labels_the_low_annotation_regime(demos, window):
    """One annotated demonstration per preference is enough for P̂ to label the other 27 (seeded)."""
    from moirl_lite.agents.posterior import PreferenceAnnotator

    torch.manual_seed(0)
    low = annotation.subsample(demos, 10, 1, seed=1)
    ann = PreferenceAnnotator(low, PREFS, window=window, hidden=(64, 64), obs_low=[0, 0], obs_high=[11, 11])
    assert len(ann.predicted) == 27
    g = torch.Generator().manual_seed(0)
    for _ in range(200):
        ann.update(g)
    assert ann.accuracy() == pytest.approx(1.0)
    truth = low.preference_index(PREFS, "preference")[~low.annotated]
    assert nmi(truth, ann.predicted) == pytest.approx(1.0)


def test_disentanglement_of_the_experts_and_of_a_preference_blind_policy(demos):
    """The experts themselves score NMI 1 / ENT 0; a policy that ignores ω scores NMI 0."""
    from moirl_lite.envs.continuous_dst import ENV_ID
    from moirl_lite.evaluate import actor_policy
    from moirl_lite.experiment import disentanglement, train_classifier
    from moirl_lite.nets import load_actor

    classifier = train_classifier(demos, PREFS, steps=300, hidden=(64, 64))
    experts = [actor_policy(load_actor(project_root() / f"data/dst/expert_{j}.pt")[0], deterministic=False)
               for j in range(3)]

    def by_preference(obs, w):
        return experts[int(np.argmin([np.abs(np.asarray(w) - p).sum() for p in PREFS]))](obs, w)

    torch.manual_seed(0)
    good = disentanglement(by_preference, classifier, ENV_ID, PREFS, episodes=20)
    assert good["nmi"] == pytest.approx(1.0) and good["ent"] == pytest.approx(0.0)
    blind = disentanglement(lambda obs, w: experts[2](obs, PREFS[2]), classifier, ENV_ID, PREFS, episodes=20)
    assert blind["nmi"] == pytest.approx(0.0, abs=1e-9)
    assert blind["ent"] > 0.5


def test_apply_regime_names_and_noisy_preferences(demos):
    assert annotation.apply_regime(demos, "as-is") is demos
    low = annotation.apply_regime(demos, "low", seed=2)
    assert low.n_episodes == 30 and int(low.annotated.sum()) == 3
    noisy = annotation.apply_regime(demos, "noisy", seed=2)
    assert np.array_equal(noisy.annotated, low.annotated)  # the same trajectories, wrong labels on the annotated
    np.testing.assert_allclose(noisy.label[noisy.annotated],
                               [annotation.TABLE4_NOISY_2D[tuple(w)] for w in noisy.preference[noisy.annotated]])
    imb = annotation.apply_regime(demos, "imbalanced:10,5,1")
    assert imb.n_episodes == 16 and int(imb.annotated.sum()) == 3
    one = annotation.apply_regime(demos, "demos:1")  # the first demonstration of each preference, labelled
    assert one.n_episodes == 3 and one.annotated.all()
    first = [int(np.flatnonzero(np.all(np.isclose(demos.preference, w), axis=1))[0]) for w in PREFS]
    np.testing.assert_array_equal(one.obs, demos.select(np.array(first)).obs)
    sparse = annotation.apply_regime(demos, "demos:1/4")  # and every 4th step of it, from the first
    np.testing.assert_array_equal(sparse.lengths, (one.lengths + 3) // 4)
    np.testing.assert_array_equal(sparse.obs[: sparse.lengths[0]], one.obs[: one.lengths[0]][::4])
    kept_last = (one.lengths - 1) % 4 == 0  # an end flag survives only with its step
    ends = np.cumsum(sparse.lengths) - 1
    np.testing.assert_array_equal(sparse.terminated[ends] | sparse.truncated[ends], kept_last)
    with pytest.raises(ValueError, match="demos:k or demos:k/n"):
        annotation.apply_regime(demos, "demos:one")
    assert annotation.label_preferences("noisy", PREFS) == [[0.8, 0.2], [0.4, 0.6], [0.2, 0.8]]
    assert annotation.label_preferences("low", PREFS) == PREFS
    with pytest.raises(ValueError, match="regime"):
        annotation.apply_regime(demos, "most")
    with pytest.raises(ValueError, match="100 were asked"):
        annotation.apply_regime(demos, "one-percent")  # the 10-per-preference file is too small
    with pytest.raises(ValueError, match="Table 4"):
        annotation.label_preferences("noisy", [[0.7, 0.3]])


def test_annotator_accuracy_under_wrong_labels(demos):
    """With Table 4's labels, "correct" means the label the expert's own annotated trajectory carries."""
    from moirl_lite.agents.posterior import PreferenceAnnotator

    torch.manual_seed(0)
    noisy = annotation.apply_regime(demos, "noisy", seed=1)
    wrong = annotation.label_preferences("noisy", PREFS)
    ann = PreferenceAnnotator(noisy, wrong, window=None, hidden=(64, 64), obs_low=[0, 0], obs_high=[11, 11])
    np.testing.assert_array_equal(ann.true_index, noisy.preference_index(PREFS, "preference")[~noisy.annotated])
    g = torch.Generator().manual_seed(0)
    for _ in range(200):
        ann.update(g)
    assert ann.accuracy() == pytest.approx(1.0)


LOW_RUNS = sorted((project_root() / "results/dst_pa").glob("low_full_seed*.json"))


def test_every_low_annotation_run_ships_its_network_and_a_mean_action_measurement():
    """Chapter 5's Table 1 reads a mean-action NMI for every low-annotation run; it is measured from the run's
    own best network, which the run saved with --actor-out."""
    from moirl_lite.provenance import read_results

    assert len(LOW_RUNS) >= 3
    for path in LOW_RUNS:
        run = read_results(path)
        command = run["provenance"]["command"]
        network = command[command.index("--actor-out") + 1]
        assert (project_root() / network).exists(), f"{path.name} names {network}, which is not in the repository"
        config = read_results(path.parent / "mean_action" / path.name)["provenance"]["config"]
        assert config["actor"] == network and config["policy"] == "mean" and config["seed"] == run["provenance"]["seed"]


@pytest.mark.parametrize("path", LOW_RUNS, ids=lambda p: p.stem)
def test_shipped_moiq_pa_networks_reproduce_their_results(path, demos, one_torch_thread):
    """The saved best network replays the run's best scores with its mean action, and measured again it gives
    the mean-action file's classes (DST starts in one cell: 100 mean-action episodes are one episode)."""
    from moirl_lite.envs.continuous_dst import ENV_ID
    from moirl_lite.evaluate import actor_policy, rollout
    from moirl_lite.experiment import actor_disentanglement
    from moirl_lite.nets import load_actor
    from moirl_lite.provenance import read_results

    run, mean = read_results(path), read_results(path.parent / "mean_action" / path.name)
    actor, meta = load_actor(project_root() / mean["provenance"]["config"]["actor"])
    assert meta["env_id"] == ENV_ID and meta["preferences"] == PREFS
    best = run["results"]["best"]
    for w, expected in zip(PREFS, best["vector_return"]):
        again = rollout(actor_policy(actor), ENV_ID, w, episodes=1)
        np.testing.assert_allclose(again.vector_returns[0], expected, atol=1e-6)
    again = actor_disentanglement(actor, demos, PREFS, episodes=4, seed=meta["seed"], deterministic=True)
    np.testing.assert_array_equal(np.array(again["confusion"]) * 25, mean["results"]["disentanglement"]["confusion"])
