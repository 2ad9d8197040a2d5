"""Whole experiments as the command line and the book run them: experts → demonstrations → learners → results.

Each function returns plain data (lists, floats) ready for a results file; nothing is printed.
Taught in Chapter 4.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import torch

from .demos import Demonstrations, collect_demonstrations
from .envs.continuous_dst import ENV_ID as DST_ID
from .envs.preference import make_env, reward_dim
from .evaluate import actor_policy, evaluate, normalized_scores, random_policy, summarize, transfer
from .nets import save_actor
from .preferences import sweep_for
from .train import TrainConfig, TrainResult, train

#: Reset seeds of the held-out test episodes of a best network (periodic evaluations use 10 000 onwards,
#: transfer sweeps 20 000 onwards, training episodes draw theirs from the run's generator).
TEST_SEED = 30_000

#: Reset seeds of the validation episodes that re-score a run's shortlist (:func:`select_network`).
VALIDATION_SEED = 40_000

#: Reference points for the hypervolume of each environment's transfer sweep (Tables 3, 6). DST: no
#: treasure and 25 steps (Chapter 4). MuJoCo (Chapter 6): no progress and the largest control cost a
#: 1 000-step episode can pay, −act_dim per step (a sweep point that does worse adds no volume).
HV_REFERENCE = {
    "moirl_lite/ContinuousDST-v0": [0.0, -25.0],
    "mo-halfcheetah-v5": [0.0, -6000.0],
    "moirl_lite/MoWalker-v0": [0.0, -6000.0],
    "moirl_lite/MoAnt-v0": [0.0, -8000.0],
    "mo-hopper-v5": [0.0, 0.0, -3000.0],
}


def actor_meta(config: TrainConfig, env_id: str | None = None) -> dict:
    env = make_env(env_id or config.env_id)
    meta = {"obs_dim": env.observation_space.shape[0], "act_dim": env.action_space.shape[0],
            "pref_dim": len(config.preferences[0]), "hidden": list(config.hidden),
            "obs_low": env.observation_space.low.tolist(), "obs_high": env.observation_space.high.tolist(),
            "env_id": config.env_id, "preferences": config.preferences, "algo": config.algo, "seed": config.seed}
    env.close()
    return meta


def save_trained_actor(result: TrainResult, path) -> None:
    save_actor(result.actor, path, actor_meta(result.config))


def random_scores(env_id: str, preferences, episodes: int = 100, seed: int = 0) -> list[float]:
    """Mean ωᵀ-return of uniformly random actions for each preference (the 0 of normalized return).

    Random actions ignore ω, so one set of ``episodes`` serves every preference: their mean vector return,
    scalarized by each ω (the first preference's score is what a rollout under it alone would give). The mean
    is computed once per process for each environment, episode count and seed: on MuJoCo, 100 random episodes
    are 100 000 environment steps.
    """
    returns = np.array(_random_vector_return(env_id, int(episodes), int(seed)))
    return [float(returns @ w) for w in np.atleast_2d(np.asarray(preferences, dtype=float))]


@functools.lru_cache(maxsize=64)
def _random_vector_return(env_id: str, episodes: int, seed: int) -> tuple[float, ...]:
    env = make_env(env_id)
    policy = random_policy(env.action_space, seed)
    first = np.zeros(reward_dim(env))
    first[0] = 1.0  # any ω: the rollout's vector returns do not depend on it
    env.close()
    return tuple(evaluate(policy, env_id, [first], episodes, seed)[0].mean_vector_return.tolist())


def expert_scores(demos: Demonstrations, preferences) -> list[float]:
    """Mean ωᵀ-return of each preference's demonstrations (the 1 of normalized return, Table 5)."""
    R = demos.vector_returns()
    scores = []
    for w in np.asarray(preferences, dtype=float):
        mine = np.all(np.isclose(demos.preference, w), axis=1)
        if not mine.any():
            raise ValueError(f"No demonstrations for preference {w.tolist()}.")
        scores.append(float((R[mine] @ w).mean()))
    return scores


def collect_from_experts(experts: list, env_id: str, episodes: int = 10, seed: int = 0,
                         deterministic: bool = False) -> Demonstrations:
    """Demonstrations from ``[(actor, ω), ...]``: ``episodes`` per expert, labelled with its ω.

    Seeded: the same experts and ``seed`` give the same file (environment resets and the actors'
    action noise are both drawn from ``seed``).
    """
    from .demos import concatenate

    torch.manual_seed(seed)
    sets = [collect_demonstrations(actor_policy(actor, deterministic), env_id, w, episodes, seed + 1000 * i)
            for i, (actor, w) in enumerate(experts)]
    return concatenate(*sets)


def score_policy(actor, env_id: str, preferences, demos: Demonstrations, episodes: int = 10,
                 random: list[float] | None = None, keep_paths: bool = False, true_preferences=None,
                 seed: int = 10_000) -> dict:
    """Vector and scalar returns per preference and the normalized return against random and expert.

    ``actor`` is an :class:`~moirl_lite.nets.Actor` (its mean action is played) or a policy ``act(obs, ω)``.
    The policy is run conditioned on ``preferences``; its returns are scalarized and compared with
    the demonstrators of ``true_preferences`` (default: the same). They differ when the learner was
    told wrong labels (Table 4): π(·|s, ω_label) is judged by the preference of the expert it imitates.
    ``keep_paths`` adds each preference's first evaluation episode as a list of observations.
    Episode i starts from reset seed ``seed + i``; the default is that of the periodic evaluations.
    """
    true_preferences = preferences if true_preferences is None else true_preferences
    act = actor_policy(actor) if isinstance(actor, torch.nn.Module) else actor  # an Actor or an act(obs, ω)
    rolls = evaluate(act, env_id, preferences, episodes, seed=seed, keep_paths=keep_paths)
    random = random if random is not None else random_scores(env_id, true_preferences)
    expert = expert_scores(demos, true_preferences)
    summary = summarize(rolls)
    summary["scalar_return"] = [float((r.vector_returns @ np.asarray(w)).mean()) for r, w in zip(rolls, true_preferences)]
    return {"preferences": np.asarray(preferences).tolist(), "true_preferences": np.asarray(true_preferences).tolist(),
            **summary,
            "random_score": random, "expert_score": expert,
            "normalized_return": normalized_scores(summary["scalar_return"], random, expert).tolist(),
            **({"paths": [r.paths[0].tolist() for r in rolls]} if keep_paths else {})}


def sweep_policy(actor, env_id: str, episodes: int = 5) -> dict:
    """The paper's transfer sweep with HV and EUM (Tables 3, 6): ω = [1 − 0.05i, 0.05i], i = 1..19, for
    two objectives, Figure 10's three simplex edges for three (:func:`~moirl_lite.preferences.sweep_for`)."""
    ref = HV_REFERENCE[env_id]
    out = transfer(actor_policy(actor), env_id, sweep_for(len(ref)), ref, episodes)
    return {k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in out.items()}


def best_network(result: TrainResult):
    """The actor of the run's best periodic evaluation (the final actor if nothing was ranked)."""
    import copy

    actor = copy.deepcopy(result.agent.actor)
    if result.best_actor is not None:
        actor.load_state_dict(result.best_actor)
    return actor


def select_network(result: TrainResult, mean_score, episodes: int) -> tuple[TrainResult, dict]:
    """Re-score the run's shortlist, its few best periodic evaluations (:data:`~moirl_lite.train.SHORTLIST`), on
    ``episodes`` validation episodes per preference (reset seeds from :data:`VALIDATION_SEED`), and keep the best.

    A periodic evaluation of 3 episodes on a robot that can fall rewards luck: a network that falls in one
    episode of three is chosen as often as one that never falls, and its held-out score then drops (Chapter 6).
    ``mean_score(actor, episodes, seed) -> float`` is the mean normalized return. Returns the result with
    that network as its best, and what the selection measured. Validation episodes are neither the periodic
    ones nor the held-out test's, so the test stays unbiased (Table 5's "best model", chosen more carefully).
    """
    import copy
    import dataclasses

    rows, actor = [], copy.deepcopy(result.agent.actor)
    for candidate in result.shortlist:
        actor.load_state_dict(candidate["actor"])
        rows.append({"step": candidate["step"], "periodic": candidate["score"],
                     "validation": float(mean_score(actor, episodes, VALIDATION_SEED))})
    chosen = int(np.argmax([r["validation"] for r in rows]))  # the first of equals: the higher periodic score
    picked = result.shortlist[chosen]
    selection = {"episodes": episodes, "seed": VALIDATION_SEED, "candidates": rows, "chosen_step": picked["step"]}
    return dataclasses.replace(result, best_step=picked["step"], best_actor=picked["actor"]), selection


def learn_from_demos(config: TrainConfig, demos: Demonstrations, run_dir=None, progress: bool = True,
                     sweep: bool = True, sweep_episodes: int = 1, keep_paths: bool = False,
                     true_preferences=None, test_episodes: int = 10,
                     expert_demos: Demonstrations | None = None, random_episodes: int = 100
                     ) -> tuple[TrainResult, dict]:
    """Train MOIQ / IQ / BC on ``demos`` and score it: per-preference returns, normalized return, sweep.

    Scores are reported twice: for the final network (``final``) and for the network of the
    periodic evaluation with the highest mean normalized return (``best``, the protocol of the
    paper's Table 5 and Figure 3). ``best`` reuses the evaluation episodes that chose it, so it is biased
    upwards; ``test`` scores the same network on ``test_episodes`` other episodes (reset seeds from
    :data:`TEST_SEED`), as the paper's Table 2 tests its best model afresh. The transfer sweep uses the best network. For IQ
    (single-objective) pass one preference in ``config.preferences``. ``true_preferences`` are the
    demonstrators' real preferences when the learner was told others (see :func:`score_policy`).
    ``expert_demos`` are the demonstrations whose mean return is the expert's score (default: ``demos``); the
    command line passes the whole file, so a learner given some of it is still measured against every one.
    ``random_episodes`` random episodes are the 0 of the normalized return (:func:`random_scores`).
    With ``config.select_episodes`` > 0 the best network is the shortlist's best on validation episodes
    (:func:`select_network`), and ``selection`` in the results records each candidate's two scores and the
    held-out test of the network the periodic evaluations alone would have chosen (``periodic_best_test``).
    With ``config.evaluate_trained`` the trained actor's track is scored the same way, as ``out["trained"]``
    (``result.trained``), beside the averaged actor's (Chapter 6).
    """
    torch.set_num_threads(1)
    scored = demos if expert_demos is None else expert_demos
    W_true = np.asarray(config.preferences if true_preferences is None else true_preferences, dtype=float)
    random = random_scores(config.env_id, W_true, random_episodes)
    expert = expert_scores(scored, W_true)

    def mean_normalized(row):
        scores = (np.asarray(row["vector_return"]) * W_true).sum(1)
        return float(np.mean(normalized_scores(scores, random, expert)))

    result = train(config, demos, run_dir=run_dir, progress=progress, score=mean_normalized)
    held_out = lambda actor: score_policy(actor, config.env_id, config.preferences, scored, test_episodes, random,
                                          true_preferences=W_true.tolist(), seed=TEST_SEED)
    episodes = config.eval_episodes
    score = lambda actor: score_policy(actor, config.env_id, config.preferences, scored, episodes, random,
                                       keep_paths, W_true.tolist())

    def scored_track(result: TrainResult) -> tuple[TrainResult, dict]:  # one actor's evaluations into results
        periodic, selection = result, None
        if config.select_episodes > 0 and result.shortlist:
            played = lambda actor, k, seed: mean_normalized(
                score_policy(actor, config.env_id, config.preferences, scored, k, random, seed=seed))
            result, selection = select_network(result, played, config.select_episodes)
        final = score(result.actor)
        best_actor = best_network(result)
        best = score(best_actor)
        test = held_out(best_actor)
        if selection is not None:  # the other rule's choice on the same held-out episodes (tested once if the same)
            same = periodic.best_step == result.best_step
            selection["periodic_best_test"] = (test if same else held_out(best_network(periodic)))["normalized_return"]
        out = {"algo": config.algo, "final": final, "best": dict(best, step=result.best_step),
               "test": dict(test, step=result.best_step, episodes=test_episodes),
               "history": result.history, "losses": result.losses, "train_wall_time_s": result.wall_time,
               "resumed_from": result.resumed_from, **({"selection": selection} if selection else {})}
        if sweep:
            out["sweep"] = sweep_policy(best_actor, config.env_id, sweep_episodes)
        return result, out

    trained = result.trained
    result, out = scored_track(result)
    if trained is not None:  # evaluate_trained: the trained actor's results, scored alike, under "trained"
        trained, out["trained"] = scored_track(trained)
        result = dataclasses.replace(result, trained=trained)
    return result, out


def learn_gail(config, env_id: str, preference, demos: Demonstrations, run_dir=None,
               test_episodes: int = 10) -> dict:
    """GAIL for one preference (Table 5's baseline, :func:`~moirl_lite.agents.gail.train_gail`), scored by the
    learners' protocol of :func:`learn_from_demos`: a periodic evaluation every ``config.eval_every`` steps
    (at the end of the rollout that crosses it), the best one's network tested on ``test_episodes`` held-out
    episodes, and the final network. ``run_dir/checkpoint.pt`` is written every ``config.checkpoint_every``
    steps and resumed from when it exists. A resumed run continues from its last checkpoint but is not
    step-for-step the uninterrupted one: Stable-Baselines3 keeps the environments' state outside it."""
    return _learn_adversarial(config, env_id, [preference], demos, run_dir, test_episodes, "gail")[0]


def learn_infogail(config, env_id: str, preferences, demos: Demonstrations, run_dir=None,
                   test_episodes: int = 10, disentangle: int = 0, semi_supervised: bool = False,
                   expert_demos: Demonstrations | None = None) -> dict:
    """InfoGAIL on every preference's demonstrations, unlabelled (Tables 1 and 6; Figure 1c), by
    :func:`learn_gail`'s protocol. Each evaluation first matches codes to preferences (:func:`match_codes`), and
    its score is the matched mean normalized return; ``codes`` in each block says which code played which
    preference. ``semi_supervised=True`` is Ess-InfoGAIL (Tables 1, 2 and 6), which learns from the annotated
    demonstrations that code j is ``preferences[j]``: no matching, its ``codes`` are 0..n−1. ``disentangle`` > 0
    adds Table 1's NMI/ENT of the best network over that many episodes per code, classified by the network
    fitted to all demonstrations (``expert_demos``, default ``demos``) with their true preferences, under both
    of Chapter 5's protocols (the Gaussian's mean and samples); NMI does not depend on the matching."""
    from .agents.gail import infogail_policy

    W = np.asarray(preferences, dtype=float).tolist()
    kind = "ess_infogail" if semi_supervised else "infogail"
    out, best, codes = _learn_adversarial(config, env_id, W, demos, run_dir, test_episodes, kind)
    if disentangle:
        classifier = train_classifier(demos if expert_demos is None else expert_demos, W, seed=config.seed)
        out["disentanglement"] = {}
        for name, deterministic in (("mean action", True), ("sampled", False)):
            torch.manual_seed(config.seed)
            found = disentanglement(infogail_policy(best, W, codes, deterministic), classifier, env_id, W,
                                    disentangle)
            out["disentanglement"][name] = {**found, "episodes": disentangle}
    return out


def code_rollouts(ppo, env_id: str, preferences, episodes: int, seed: int = 10_000) -> list:
    """Each latent code of an InfoGAIL learner (one per preference) played for ``episodes`` evaluation episodes
    with its mean action, as :class:`~moirl_lite.evaluate.Rollouts`. The policy does not read ω, so one set of
    episodes per code serves every preference it may be given (:func:`as_played`)."""
    from .agents.gail import ppo_policy

    n = len(preferences)
    return [evaluate(ppo_policy(ppo, c, n), env_id, preferences[:1], episodes, seed)[0] for c in range(n)]


def as_played(rolls: list, preferences, codes) -> list:
    """The episodes of :func:`code_rollouts` as :func:`~moirl_lite.evaluate.evaluate` returns them for a policy
    that plays preference j with code ``codes[j]``."""
    import dataclasses

    return [dataclasses.replace(rolls[c], preference=np.asarray(w, dtype=float)) for w, c in zip(preferences, codes)]


def match_codes(rolls: list, preferences, random, expert) -> list[int]:
    """The latent code each preference is played with: of all one-to-one assignments of InfoGAIL's codes to
    ``preferences``, the one with the highest mean normalized return, each code's episodes (``rolls``, from
    :func:`code_rollouts`) scalarized by the preference it is given. The paper leaves InfoGAIL out of its Table 2
    because its codes have no fixed preference; this is the assignment most favourable to it."""
    score = np.array([[normalized_scores([np.dot(r.mean_vector_return, w)], [random[j]], [expert[j]])[0]
                       for j, w in enumerate(preferences)] for r in rolls])  # [code, preference]
    return best_assignment(score)


def best_assignment(score) -> list[int]:
    """``codes[j]``, the code given to preference j, over all one-to-one assignments the one with the highest
    total ``score[code, preference]`` (n! of them: n is the number of training preferences, 3 to 5 here)."""
    import itertools

    score = np.asarray(score, dtype=float)
    n = len(score)
    return list(max(itertools.permutations(range(n)), key=lambda p: sum(score[c, j] for j, c in enumerate(p))))


def _learn_adversarial(config, env_id: str, W, demos: Demonstrations, run_dir, test_episodes: int, kind: str):
    """The loop :func:`learn_gail` and :func:`learn_infogail` share: periodic evaluation, checkpoints, resume,
    best, test and final scores. ``kind``: "gail", "infogail" or "ess_infogail". Returns the results, the best
    PPO policy and (with codes) the code each preference is played with."""
    import copy
    import math
    import time
    from pathlib import Path

    from .agents.gail import infogail_policy, ppo_policy, train_ess_infogail, train_gail, train_infogail
    from .train import load_checkpoint, save_checkpoint

    W = [list(map(float, w)) for w in W]
    codes = kind != "gail"
    random, expert = random_scores(env_id, W), expert_scores(demos, W)
    fixed = list(range(len(W))) if kind == "ess_infogail" else None  # Ess-InfoGAIL's code j is preference j
    ckpt = Path(run_dir) / "checkpoint.pt" if run_dir else None
    run = {"history": [], "losses": [], "elapsed": 0.0,
           "best": {"step": None, "score": -math.inf, "policy": None, "codes": None}}
    key = W if codes else W[0]
    resume = None
    if ckpt is not None and ckpt.exists():
        state = load_checkpoint(ckpt)
        written, now = dict(state["config"]), config.to_dict()
        grew = written.pop("steps") <= now.pop("steps")  # only a larger `steps` may continue a run
        if written != now or not grew or state["env_id"] != env_id or state["preference"] != key:
            raise ValueError(f"{ckpt} was written by a different {kind} run; use another run_dir "
                             "(only a larger `steps` may continue a run).")
        resume, run = state["learner"], state["run"]
    resumed_from = resume["step"] if resume else None
    start = time.perf_counter() - run["elapsed"]
    policy = lambda p, c: infogail_policy(p, W, c) if codes else ppo_policy(p)

    def crossed(every: int, step: int) -> bool:  # this round passed a multiple of `every`, or ended the run
        return step // every > (step - config.rollout) // every or step >= config.steps

    def matched(ppo):  # each code's evaluation episodes, and the code each preference is played with
        rolls = code_rollouts(ppo, env_id, W, config.eval_episodes)
        return rolls, fixed or match_codes(rolls, W, random, expert)

    def after_round(step, ppo, disc, info, snapshot):
        run["losses"].append([step, info])
        if crossed(config.eval_every, step):
            if codes:  # the matching's episodes are the evaluation's: the policy does not read ω
                rolls, played = matched(ppo)
                rolls = as_played(rolls, W, played)
            else:
                played, rolls = None, evaluate(ppo_policy(ppo), env_id, W, config.eval_episodes)
            row = {"step": step, **summarize(rolls), **({"codes": played} if codes else {})}
            run["history"].append(row)
            score = float(np.mean(normalized_scores(row["scalar_return"], random, expert)))
            if score > run["best"]["score"]:
                run["best"] = {"step": step, "score": score, "policy": copy.deepcopy(ppo.policy.state_dict()),
                               "codes": played}
        if ckpt is not None and crossed(config.checkpoint_every, step):
            run["elapsed"] = time.perf_counter() - start
            ckpt.parent.mkdir(parents=True, exist_ok=True)
            save_checkpoint(ckpt, {"config": config.to_dict(), "env_id": env_id, "preference": key,
                                   "learner": snapshot(), "run": run})

    if kind == "ess_infogail":
        ppo = train_ess_infogail(env_id, W, demos, config, after_round, resume)[0]
    elif kind == "infogail":
        ppo = train_infogail(env_id, W, demos, config, config.info_weight, after_round, resume)[0]
    else:
        ppo = train_gail(env_id, W[0], demos, config, callback=after_round, resume=resume)[0]
    best = copy.deepcopy(ppo.policy)
    if run["best"]["policy"] is not None:
        best.load_state_dict(run["best"]["policy"])
    best_codes = run["best"]["codes"]
    final_codes = matched(ppo)[1] if codes else None
    paths = codes and env_id == DST_ID  # Figure 1c's paths; a robot's would be megabytes per results file
    scores = lambda p, c, episodes, **seed: score_policy(policy(p, c), env_id, W, demos, episodes, random,
                                                         keep_paths=paths, **seed)
    with_codes = lambda block, c: {**block, "codes": c} if codes else block
    step = run["best"]["step"]
    out = {"algo": kind,
           "final": with_codes(scores(ppo.policy, final_codes, config.eval_episodes), final_codes),
           "best": with_codes(dict(scores(best, best_codes, config.eval_episodes), step=step), best_codes),
           "test": with_codes(dict(scores(best, best_codes, test_episodes, seed=TEST_SEED), step=step,
                                   episodes=test_episodes), best_codes),
           "history": run["history"], "losses": run["losses"], "train_wall_time_s": time.perf_counter() - start,
           "resumed_from": resumed_from}
    return out, best, best_codes


def read_runs(pattern: str, root=None) -> list[dict]:
    """All results files matching ``pattern`` under ``root/results`` (sorted), read with provenance."""
    from .config import project_root
    from .provenance import read_results

    base = (project_root() if root is None else root) / "results"
    paths = sorted(base.glob(pattern))
    if not paths:
        raise FileNotFoundError(f"No results files match {base / pattern}; see results/README.md for the commands.")
    return [dict(read_results(p), path=str(p)) for p in paths]


def mean_std(values) -> tuple[np.ndarray, np.ndarray]:
    """Mean and (population) standard deviation over the first axis, as the paper's tables report."""
    v = np.asarray(values, dtype=float)
    return v.mean(0), v.std(0)


def train_classifier(demos: Demonstrations, preferences, window: int | None = None, steps: int = 500,
                     seed: int = 0, hidden=(128, 128)):
    """The evaluation classifier of Table 1: a :class:`PosteriorNet` fitted to *all* demonstrations with
    their true preferences (it never sees the learner). Returns the network."""
    from .agents.posterior import PosteriorNet, pack_windows, posterior_objective, trajectory_windows

    torch.manual_seed(seed)
    env = make_env(demos.env_id)
    net = PosteriorNet(demos.obs.shape[1], demos.act.shape[1], len(preferences), hidden,
                       env.observation_space.low, env.observation_space.high)
    env.close()
    windows = trajectory_windows(demos.lengths, window)
    o, a, m = pack_windows(demos.obs, demos.act, demos.starts, windows)
    y = torch.as_tensor(demos.preference_index(preferences, "preference")[windows[:, 0]])
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(steps):
        loss = -posterior_objective(net(o, a, m), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net.eval()


def disentanglement(policy, classifier, env_id: str, preferences, episodes: int = 100, window: int | None = None,
                    seed: int = 30_000) -> dict:
    """NMI and ENT (paper Table 1) of ``policy(obs, ω)``: roll out ``episodes`` per preference, classify
    each trajectory with ``classifier`` and compare the classes with the preferences that made them.

    Pass a sampling policy (``actor_policy(actor, deterministic=False)``): on a deterministic world a
    deterministic policy plays the same episode 100 times."""
    from .agents.posterior import predict_trajectories
    from .demos import collect_demonstrations, concatenate
    from .metrics import average_entropy, confusion_matrix, nmi

    rolls = concatenate(*[collect_demonstrations(policy, env_id, w, episodes, seed + 1000 * j)
                          for j, w in enumerate(preferences)])
    truth = rolls.preference_index(preferences, "preference")
    pred = predict_trajectories(classifier, rolls.obs, rolls.act, rolls.lengths, window).argmax(1)
    return {"nmi": nmi(truth, pred), "ent": average_entropy(truth, pred, len(preferences)),
            "confusion": confusion_matrix(truth, pred, len(preferences)).tolist()}


def actor_disentanglement(actor, demos: Demonstrations, preferences, true_preferences=None, episodes: int = 100,
                          seed: int = 0, deterministic: bool = False, classifier=None) -> dict:
    """Table 1 for a trained actor: fit the evaluation classifier to *all* of ``demos`` with their true
    preferences (:func:`train_classifier`, seeded by ``seed``), then :func:`disentanglement` of the actor's
    episodes under ``preferences`` (the labels it was trained with: Table 4's wrong ones under ``noisy``).

    ``deterministic=False`` samples the stochastic policy (torch seeded by ``seed``, so a call repeats);
    ``True`` plays its mean action, the policy that our ``best`` scores (Table 2) are measured with. On a
    world with a fixed start, such as continuous DST, the mean action plays one episode per preference, so
    NMI then asks only whether the preferences' paths are classified as their own experts'. ``classifier``: one
    this function made before with the same arguments (it is seeded, so both protocols can share it). Chapter 5.
    """
    if classifier is None:
        classifier = train_classifier(demos, preferences if true_preferences is None else true_preferences,
                                      seed=seed)
    torch.manual_seed(seed)
    out = disentanglement(actor_policy(actor, deterministic=deterministic), classifier, demos.env_id, preferences,
                          episodes=episodes)
    return {**out, "policy": "mean action" if deterministic else "sampled", "episodes": episodes}
