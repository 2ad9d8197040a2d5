"""The command line end to end on a tiny budget: files, provenance, resume (Chapter 4)."""

import json

import numpy as np
import pytest

from moirl_lite.cli import run
from moirl_lite.demos import Demonstrations
from moirl_lite.provenance import read_results

TINY = ["--steps", "300", "--warmup", "100", "--hidden", "16,16", "--batch-size", "32", "--eval-every", "150",
        "--no-progress"]


def test_expert_collect_train_evaluate(tmp_path):
    e = [tmp_path / f"e{i}.pt" for i in range(2)]
    for i, w in enumerate(["0.9,0.1", "0.1,0.9"]):
        assert run(["train-expert", "--preference", w, "--seed", str(i), *TINY, "--out", str(e[i]),
                     "--results", str(tmp_path / f"e{i}.json")]) == 0
    run(["collect", "--experts", str(e[0]), str(e[1]), "--episodes", "2", "--out", str(tmp_path / "d.npz"),
          "--results", str(tmp_path / "d.json")])
    demos = Demonstrations.load(tmp_path / "d.npz")
    assert demos.n_episodes == 4
    np.testing.assert_allclose(demos.preference, [[0.9, 0.1]] * 2 + [[0.1, 0.9]] * 2)

    config = tmp_path / "c.json"
    config.write_text(json.dumps({"preferences": [[0.9, 0.1], [0.1, 0.9]], "beta": 2.0}))
    args = ["train", "--algo", "moiq", "--config", str(config), "--demos", str(tmp_path / "d.npz"), *TINY,
            "--run-dir", str(tmp_path / "run"), "--actor-out", str(tmp_path / "best.pt"),
            "--results", str(tmp_path / "m.json")]
    run(args)
    first = read_results(tmp_path / "m.json")
    prov = first["provenance"]
    assert prov["config"]["beta"] == 2.0 and prov["config"]["steps"] == 300  # file, then flags
    assert prov["command"][:4] == ["python", "-m", "moirl_lite", "train"]
    assert set(prov) >= {"seed", "git", "wall_time_s", "machine", "versions", "written"}
    assert len(first["results"]["sweep"]["points"]) == 19
    assert (tmp_path / "run" / "checkpoint.pt").exists()
    run(args)  # the finished checkpoint is resumed: same numbers, no new training
    again = read_results(tmp_path / "m.json")
    assert again["results"]["history"] == first["results"]["history"]
    assert again["results"]["final"] == first["results"]["final"]

    run(["evaluate", "--actor", str(tmp_path / "best.pt"), "--demos", str(tmp_path / "d.npz"), "--episodes", "1",
          "--no-sweep", "--results", str(tmp_path / "ev.json")])
    ev = read_results(tmp_path / "ev.json")["results"]["scores"]
    assert ev["normalized_return"] == pytest.approx(first["results"]["best"]["normalized_return"])

    from moirl_lite.nets import load_actor
    from moirl_lite.replay import check_replay, weights_digest

    run(["replay", "--actor", str(tmp_path / "best.pt"), "--episodes", "2", "--seed", "7",
          "--results", str(tmp_path / "rp.json")])
    record = read_results(tmp_path / "rp.json")["results"]["replay"]
    best, _ = load_actor(tmp_path / "best.pt")
    assert record["weights"] == weights_digest(best) == first["results"]["actor_weights"]
    assert record["seed"] == 7 and np.shape(record["lengths"]) == (2, 2)
    assert check_replay(best, record)["path"] == "exact" and check_replay(best, record)["ok"]

    chosen = [*args[:-4], "--actor-out", str(tmp_path / "chosen.pt"), "--results", str(tmp_path / "s.json"),
              "--select-episodes", "2"]
    run(chosen)  # the finished run again, its network chosen by validation episodes: no new training
    selected = read_results(tmp_path / "s.json")["results"]
    assert selected["history"] == first["results"]["history"]
    rows = selected["selection"]["candidates"]
    assert selected["test"]["step"] == max(rows, key=lambda r: r["validation"])["step"]
    assert selected["actor_weights"] == weights_digest(load_actor(tmp_path / "chosen.pt")[0])


def test_bad_demo_file_is_a_clear_error(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable demonstration file"):
        run(["train", "--algo", "bc", "--demos", str(tmp_path / "junk.npz"), *TINY])


def test_collect_is_seeded(tmp_path):
    e = tmp_path / "e.pt"
    run(["train-expert", "--preference", "0.5,0.5", *TINY, "--out", str(e)])
    for k in (1, 2):
        run(["collect", "--experts", str(e), "--episodes", "3", "--seed", "7", "--out", str(tmp_path / f"d{k}.npz")])
    a, b = (Demonstrations.load(tmp_path / f"d{k}.npz") for k in (1, 2))
    np.testing.assert_array_equal(a.act, b.act)


def test_moiq_pa_noisy_regime_is_scored_against_the_true_experts(tmp_path):
    """Under ``--regime noisy`` the learner is told Table 4's wrong preferences; its scores and NMI/ENT
    are still computed against the demonstrators' true preferences."""
    from moirl_lite.demos import collect_demonstrations, concatenate
    from moirl_lite.envs.continuous_dst import ENV_ID

    def scripted(obs, pref):  # right until column 1 + 8ω₁, then down
        return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)

    prefs = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
    concatenate(*[collect_demonstrations(scripted, ENV_ID, w, 10, seed=i) for i, w in enumerate(prefs)]
                ).save(tmp_path / "d.npz")
    run(["train", "--algo", "moiq_pa", "--demos", str(tmp_path / "d.npz"), *TINY, "--regime", "noisy",
          "--window", "10", "--disentangle", "3", "--no-sweep", "--actor-out", str(tmp_path / "pa.pt"),
          "--results", str(tmp_path / "pa.json")])
    out = read_results(tmp_path / "pa.json")
    res, config = out["results"], out["provenance"]["config"]
    assert config["preferences"] == [[0.8, 0.2], [0.4, 0.6], [0.2, 0.8]]
    assert config["true_preferences"] == prefs and config["regime"] == "noisy"
    assert res["annotated"] == 3 and res["trajectories"] == 30
    best = res["best"]
    assert best["true_preferences"] == prefs
    R, W = np.asarray(best["vector_return"]), np.asarray(prefs)
    np.testing.assert_allclose(best["scalar_return"], (R * W).sum(1), atol=1e-9)
    confusion = np.asarray(res["disentanglement"]["confusion"])  # rows: true preference, columns: class
    assert confusion.sum() == 3 * 3 and confusion.sum(1).tolist() == [3, 3, 3]
    truth, pred = np.nonzero(confusion)
    counts = confusion[truth, pred]
    from sklearn.metrics import normalized_mutual_info_score

    assert res["disentanglement"]["nmi"] == pytest.approx(
        normalized_mutual_info_score(np.repeat(truth, counts), np.repeat(pred, counts)))  # the NMI of its own table
    # the saved best network measured again from the file: the same sampled episodes and classifier
    true = "0.9,0.1;0.5,0.5;0.1,0.9"
    run(["disentangle", "--actor", str(tmp_path / "pa.pt"), "--demos", str(tmp_path / "d.npz"), "--episodes", "3",
          "--true-preferences", true, "--results", str(tmp_path / "again.json")])
    again = read_results(tmp_path / "again.json")["results"]["disentanglement"]
    sampled = {k: v for k, v in res["disentanglement"].items() if k != "mean action"}
    assert again == sampled and again["policy"] == "sampled"
    run(["disentangle", "--actor", str(tmp_path / "pa.pt"), "--demos", str(tmp_path / "d.npz"), "--episodes", "3",
          "--true-preferences", true, "--policy", "mean", "--results", str(tmp_path / "mean.json")])
    mean = read_results(tmp_path / "mean.json")
    assert mean["provenance"]["config"]["preferences"] == [[0.8, 0.2], [0.4, 0.6], [0.2, 0.8]]
    assert mean["results"]["disentanglement"] == res["disentanglement"]["mean action"]  # train records both
    C = np.asarray(mean["results"]["disentanglement"]["confusion"])
    assert C.sum() == 9 and ((C > 0).sum(1) == 1).all()  # fixed start, mean action: one episode thrice
    with pytest.raises(ValueError, match="true-preferences"):
        run(["disentangle", "--actor", str(tmp_path / "pa.pt"), "--demos", str(tmp_path / "d.npz"),
              "--true-preferences", "0.9,0.1;0.1,0.9"])
    with pytest.raises(ValueError, match="regime"):
        run(["train", "--algo", "moiq_pa", "--demos", str(tmp_path / "d.npz"), *TINY, "--regime", "lots"])


def test_mujoco_pipeline_three_objectives_and_render(tmp_path):
    """Hopper end to end: expert, deterministic demos, MOIQ with Figure 10's sweep, GIFs of the best actor."""
    prefs = ["0.8,0.1,0.1", "0.1,0.1,0.8"]
    e = [tmp_path / f"e{i}.pt" for i in range(2)]
    for i, w in enumerate(prefs):
        run(["train-expert", "--env-id", "mo-hopper-v5", "--preference", w, "--seed", str(i), *TINY, "--out", str(e[i])])
    run(["collect", "--experts", *map(str, e), "--episodes", "2", "--deterministic", "--out", str(tmp_path / "d.npz")])
    demos = Demonstrations.load(tmp_path / "d.npz", env_id="mo-hopper-v5")
    assert demos.n_episodes == 4 and demos.reward.shape[1] == 3
    run(["train", "--algo", "moiq", "--env-id", "mo-hopper-v5", "--iq-loss", "v0", "--absorbing",
          "--preferences", ";".join(prefs), "--demos", str(tmp_path / "d.npz"), *TINY,
          "--actor-out", str(tmp_path / "best.pt"), "--results", str(tmp_path / "m.json")])
    out = read_results(tmp_path / "m.json")["results"]
    assert len(out["sweep"]["points"]) == 21 and len(out["sweep"]["points"][0]) == 3  # Figure 10's 3-D sweep
    from moirl_lite.experiment import HV_REFERENCE
    from moirl_lite.metrics import hypervolume

    assert out["sweep"]["hv"] == pytest.approx(hypervolume(out["sweep"]["points"], HV_REFERENCE["mo-hopper-v5"]))
    run(["render", "--actor", str(tmp_path / "best.pt"), "--steps", "8", "--every", "4",
          "--out", str(tmp_path / "gait.gif"), "--results", str(tmp_path / "r.json")])
    rendered = read_results(tmp_path / "r.json")["results"]
    assert sorted(p.rsplit("/", 1)[-1] for p in rendered) == ["gait_0.gif", "gait_1.gif"]
    assert all((tmp_path / f"gait_{j}.gif").stat().st_size > 0 for j in range(2))


def test_train_expert_keep_best_saves_the_best_evaluation(tmp_path):
    import torch

    from moirl_lite.nets import load_actor

    run(["train-expert", "--preference", "0.9,0.1", *TINY, "--eval-every", "100", "--keep-best",
          "--run-dir", str(tmp_path / "run"), "--out", str(tmp_path / "e.pt"), "--results", str(tmp_path / "e.json")])
    res = read_results(tmp_path / "e.json")
    history, best_step = res["results"]["history"], res["results"]["best_step"]
    scores = [h["scalar_return"][0] for h in history]
    assert best_step == history[int(np.argmax(scores))]["step"] and res["provenance"]["config"]["keep_best"]
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    actor, _ = load_actor(tmp_path / "e.pt")
    best = state["shortlist"][0]  # the checkpoint's best evaluations, best first
    assert best["step"] == best_step
    for k, v in actor.state_dict().items():
        assert torch.equal(v, best["actor"][k])


def test_a_learner_given_some_demonstrations_is_scored_against_all_of_them(tmp_path):
    """``--regime demos:1/5``: BC learns from every 5th step of one demonstration per preference, and its
    normalized return still has the whole file's expert score (the mean of all ten), not that fragment's."""
    from moirl_lite.config import project_root
    from moirl_lite.experiment import expert_scores

    path = project_root() / "data/dst/demos.npz"
    run(["train", "--algo", "bc", "--demos", str(path), "--regime", "demos:1/5", "--steps", "50", "--eval-every",
         "50", "--hidden", "16,16", "--no-sweep", "--test-episodes", "1", "--no-progress",
         "--results", str(tmp_path / "bc.json")])
    out = read_results(tmp_path / "bc.json")["results"]
    demos = Demonstrations.load(path)
    assert out["trajectories"] == 3 and out["annotated"] == 3
    assert out["test"]["expert_score"] == pytest.approx(expert_scores(demos, out["test"]["preferences"]))


def test_trained_results_are_the_plain_runs_results_from_the_averaged_runs_training(tmp_path):
    """``--actor-average τ --trained-results F``: one training writes the averaged actor's results and, to F, the
    trained actor's, equal to those of the same run without the average (validation, test, NMI and network)."""
    from moirl_lite.demos import collect_demonstrations, concatenate
    from moirl_lite.envs.continuous_dst import ENV_ID

    def scripted(obs, pref):  # right until column 1 + 8ω₁, then down
        return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)

    prefs = [[0.9, 0.1], [0.1, 0.9]]
    concatenate(*[collect_demonstrations(scripted, ENV_ID, w, 10, seed=i) for i, w in enumerate(prefs)]
                ).save(tmp_path / "d.npz")
    base = ["train", "--algo", "moiq_pa", "--demos", str(tmp_path / "d.npz"), *TINY, "--preferences",
            "0.9,0.1;0.1,0.9", "--regime", "low", "--window", "10", "--disentangle", "2", "--no-sweep",
            "--select-episodes", "2"]
    run([*base, "--actor-out", str(tmp_path / "p.pt"), "--results", str(tmp_path / "plain.json")])
    both = [*base, "--actor-average", "0.05", "--actor-out", str(tmp_path / "a.pt"), "--results",
            str(tmp_path / "avg.json"), "--trained-results", str(tmp_path / "trained.json"),
            "--trained-actor-out", str(tmp_path / "t.pt")]
    run(both)
    plain, trained, averaged = (read_results(tmp_path / f"{k}.json")["results"] for k in ("plain", "trained", "avg"))
    for key in ("history", "losses", "test", "selection", "disentanglement", "actor_weights"):
        assert trained[key] == plain[key], key
    assert averaged["actor_weights"] != plain["actor_weights"]  # the averaged file keeps the average
    assert read_results(tmp_path / "trained.json")["provenance"]["config"]["evaluate_trained"] is True
    with pytest.raises(ValueError, match="--trained-results is the trained actor's results beside its moving "
                                         "average's: give --actor-average too"):
        run([*base, "--results", str(tmp_path / "x.json"), "--trained-results", str(tmp_path / "y.json")])
    (tmp_path / "c.json").write_text(json.dumps({"actor_average": 0.05, "evaluate_trained": True}))
    with pytest.raises(ValueError, match="evaluate_trained writes the trained actor's results to --trained-results"):
        run([*base, "--config", str(tmp_path / "c.json"), "--results", str(tmp_path / "x.json")])
    with pytest.raises(ValueError, match="--trained-results needs --results as well"):
        run([*base, "--actor-average", "0.05", "--trained-results", str(tmp_path / "y.json")])
    with pytest.raises(ValueError, match="--trained-results .* is also --results"):
        run([*base, "--actor-average", "0.05", "--results", str(tmp_path / "z.json"), "--trained-results",
             str(tmp_path / "z.json")])
