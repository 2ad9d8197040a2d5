"""One training loop for every agent: collect, update, evaluate, checkpoint, resume (Algorithm 1's outer loop).

``train(config, demos)`` runs SAC (experts, from the environment's reward), MOIQ / IQ (from
demonstrations, never the environment's reward) or BC (from demonstrations, no environment).
Episodes cycle through the training preferences, as in Algorithm 1. Every ``checkpoint_every``
steps, at the next episode boundary, the whole state is written to ``run_dir/checkpoint.pt``
(networks, optimizers, replay buffer, every random generator, history); a later call with the
same ``run_dir`` resumes from it and ends exactly where an uninterrupted run would. A NaN or
infinite loss stops training with :class:`TrainingDiverged`, naming the step; the last
checkpoint is left untouched. A finished run continues when called again with a larger ``steps`` and
nothing else changed (if it ended mid-episode, the continuation starts a fresh one). With ``actor_average`` = τ
the evaluations play, and the run keeps, the moving average of the actor's weights instead of the actor being
trained, which the average never feeds back into (Chapter 6); ``evaluate_trained`` also evaluates and keeps the
trained actor, as a second track of the same training (``TrainResult.trained``). Taught in Chapter 4.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from .agents import BC, MOIQ, SAC, Batch, ReplayBuffer
from .agents.buffer import preference_rows
from .agents.gail_sac import GAILSAC
from .agents.posterior import PreferenceAnnotator
from .demos import Demonstrations
from .envs.preference import PreferenceEnv, make_env
from .evaluate import actor_policy, evaluate, summarize
from .nets import soft_update
from .train_config import ALGOS, SINGLE_PREFERENCE, TrainConfig, TrainingDiverged  # noqa: F401  (re-exported: the config of a run lives beside its loop)

#: How many of the best periodic evaluations a run keeps the actors of, for ``select_episodes`` to re-score.
SHORTLIST = 5

#: Settings that only choose among a finished run's networks: a checkpoint resumes whatever their value.
EVALUATION_ONLY = ("select_episodes",)


def _training_settings(settings: dict) -> dict:
    return {k: v for k, v in settings.items() if k not in EVALUATION_ONLY}


def _only_steps_grew(written: dict, config: TrainConfig) -> bool:
    """A checkpoint of this configuration with fewer ``steps`` can be continued (``steps`` is a budget, not a
    setting). Its replay buffer must not have wrapped, so that the longer run's buffer holds the same rows."""
    written, new = _training_settings(written), _training_settings(config.to_dict_json())
    same = {k: v for k, v in written.items() if k != "steps"} == {k: v for k, v in new.items() if k != "steps"}
    return same and new["steps"] > written["steps"] and written["steps"] <= config.buffer_size


@dataclass
class TrainResult:
    config: TrainConfig
    agent: object
    history: list  # one dict per evaluation: step, per-preference mean vector and scalar returns
    losses: list  # (step, info) every 1 000 updates
    wall_time: float  # seconds of training over every call that built this run, resumed ones included
    resumed_from: int | None
    best_step: int | None = None  # the evaluation with the highest ``score`` (the paper's "best model")
    best_actor: dict | None = None  # that actor's state_dict
    shortlist: list = field(default_factory=list)  # the SHORTLIST best evaluations: {"step", "score", "actor"}, best first
    actor: object = None  # the actor the evaluations played: agent.actor, or its moving average (actor_average)
    trained: TrainResult | None = None  # evaluate_trained: the same run's trained actor, evaluated and kept alike


def observation_bounds(config: TrainConfig, obs_space, demos: Demonstrations | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The box the networks map onto [-1, 1] (:class:`~moirl_lite.nets.ObsScaler`).

    ``obs_norm="box"``: the observation space's own bounds; unbounded dimensions pass through as they are.
    ``obs_norm="demos"``: unbounded dimensions become mean ± std of the demonstrations' states, i.e. they are
    standardized. MuJoCo's joint velocities have standard deviations near 8 while ω lies in [0, 1]; left
    raw, they drown the preference input and one network struggles to act differently for different ω
    (Chapter 6). The statistics are fixed before training from data the learner is given anyway.
    """
    low, high = np.array(obs_space.low, dtype=np.float64), np.array(obs_space.high, dtype=np.float64)
    if config.obs_norm == "demos":
        if demos is None:
            raise ValueError("obs_norm='demos' standardizes by the demonstrations' states; pass demos=.")
        free = ~(np.isfinite(low) & np.isfinite(high))
        mean, std = demos.obs.mean(0), np.maximum(demos.obs.std(0), 1e-3)
        low[free], high[free] = (mean - std)[free], (mean + std)[free]
    return low, high


def build_agent(config: TrainConfig, obs_space, act_space, demos: Demonstrations | None = None):
    """The agent named by ``config.algo`` for these spaces (``demos`` only for ``obs_norm="demos"``)."""
    low, high = observation_bounds(config, obs_space, demos)
    kw = {"hidden": config.hidden, "obs_low": low, "obs_high": high}
    dims = (obs_space.shape[0], act_space.shape[0], config.preferences)
    if config.algo == "sac":
        return SAC(*dims, lr=config.lr, gamma=config.gamma, tau=config.tau, alpha=config.alpha,
                   learn_alpha=config.learn_alpha, scalar_critic=config.critic == "scalar", **kw)
    if config.algo in ("moiq", "moiq_pa", "iq"):
        return MOIQ(*dims, beta=config.beta if config.algo in ("moiq", "moiq_pa") else 0.0, critic_lr=config.critic_lr,
                    actor_lr=config.actor_lr, gamma=config.gamma, tau=config.tau, alpha=config.alpha,
                    reg_alpha=config.reg_alpha, loss=config.iq_loss,
                    absorbing=config.absorbing, consensus_grad=config.consensus_grad,
                    regularizer=config.regularizer, **kw)
    if config.algo == "gail_sac":
        pairs = np.hstack([demos.obs, demos.act])
        return GAILSAC(*dims, pairs.mean(0), pairs.std(0), lr=config.lr, gamma=config.gamma, tau=config.tau,
                       alpha=config.alpha, learn_alpha=config.learn_alpha, disc_lr=config.disc_lr,
                       grad_penalty=config.disc_grad_penalty, absorbing=config.absorbing, **kw)
    return BC(*dims, lr=config.lr, **kw)


def expert_batch_source(demos: Demonstrations, preferences, episode_labels=None) -> Batch:
    """All demonstration steps as one :class:`Batch`, labelled by their annotated preference.

    ``episode_labels`` (one preference index per trajectory) overrides the file's labels: MOIQ-PA
    passes the posterior's ω̂ for the unannotated trajectories.
    """
    if episode_labels is None:
        episode_labels = demos.preference_index(preferences, "label")
    pref = np.asarray(episode_labels)[demos.episode_index()]
    t = lambda x: torch.as_tensor(x, dtype=torch.float32)
    return Batch(t(demos.obs), t(demos.act), t(demos.reward), t(demos.next_obs),
                 t(demos.terminated), torch.as_tensor(pref, dtype=torch.long))


def sample_balanced(source: Batch, batch_size: int, n_prefs: int, generator: torch.Generator,
                    rows: list[torch.Tensor] | None = None) -> Batch:
    """``batch_size`` rows with (as nearly as possible) equal numbers from each preference.

    ``rows`` are ``source``'s row indices per preference (:func:`~moirl_lite.agents.buffer.preference_rows`),
    when the caller already has them; the draw is the same either way.
    """
    rows = preference_rows(source.pref, n_prefs) if rows is None else rows
    idx = []
    for j, own in enumerate(rows):
        if len(own) == 0:
            continue
        k = batch_size // n_prefs + (1 if j < batch_size % n_prefs else 0)
        idx.append(own[torch.randint(len(own), (k,), generator=generator)])
    idx = torch.cat(idx)
    return Batch(**{k: torch.index_select(getattr(source, k), 0, idx) for k in Batch.__dataclass_fields__})


def _check_finite(info: dict, step: int, config: TrainConfig) -> None:
    bad = {k: v for k, v in info.items() if not math.isfinite(v)}
    if bad:
        raise TrainingDiverged(f"{config.algo} loss became non-finite at step {step}: {bad}. "
                               f"Training stopped; the last checkpoint (if any) is untouched.")


def _eval_row(actor, config: TrainConfig, step: int) -> dict:
    rolls = evaluate(actor_policy(actor), config.env_id, config.preferences, config.eval_episodes)
    return {"step": step, **summarize(rolls)}


def save_checkpoint(path: Path, state: dict) -> None:
    """Atomic: an interrupted save never leaves a half-written checkpoint (:func:`moirl_lite.files.atomic_path`)."""
    from .files import atomic_path

    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_checkpoint(path: Path) -> dict:
    return torch.load(path, weights_only=True)


def learner_demos(config: TrainConfig, demos: Demonstrations | None) -> Demonstrations | None:
    """Check the demonstrations a learner is given, and return the ones it learns from (IQ: its preference's)."""
    if config.algo == "sac":
        return None
    if demos is None:
        raise ValueError(f"{config.algo} learns from demonstrations; pass demos=.")
    if demos.env_id != config.env_id:
        raise ValueError(f"Demonstrations are from {demos.env_id!r}, the run is on {config.env_id!r}.")
    if config.algo != "moiq_pa" and not demos.annotated.all():  # only MOIQ-PA may infer hidden labels
        raise ValueError(f"{config.algo} learns from every demonstration's label, but {int((~demos.annotated).sum())} "
                         f"of {demos.n_episodes} are not annotated; train moiq_pa, or give it annotated "
                         "demonstrations only (regime 'full' or 'as-is' on a fully annotated file).")
    if config.algo not in SINGLE_PREFERENCE:
        return demos
    W = np.asarray(config.preferences)
    if len(W) != 1:
        raise ValueError(f"{config.algo} is single-objective: give it exactly one preference.")
    mine = np.flatnonzero(np.all(np.isclose(demos.label, W[0]), axis=1))
    if len(mine) == 0:
        raise ValueError(f"No demonstration is labelled with {config.algo}'s preference {W[0].tolist()}.")
    return demos.select(mine)  # IQ-Learn and GAIL see only their own preference's demonstrations


class ExpertRows:
    """Eq. 8's expert batches: the annotated demonstrations (ρ_LE) and, for MOIQ-PA, the unannotated ones labelled
    with the posterior's ω̂ (ρ_e, Algorithm 2), half a batch each (``expert_mix="halves"``) or pooled."""

    def __init__(self, config: TrainConfig, demos: Demonstrations, annotator: PreferenceAnnotator | None = None):
        self.config, self.annotator, self.n = config, annotator, len(config.preferences)
        W = np.asarray(config.preferences)
        self.labelled = expert_batch_source(annotator.labelled if annotator else demos, W)
        self.labelled_rows = preference_rows(self.labelled.pref, self.n)
        self.unlabelled, self.unlabelled_rows = None, None

    def relabel(self) -> None:
        """Label the unannotated demonstrations with the posterior's current ω̂."""
        if self.annotator is not None and self.annotator.unlabelled is not None:
            self.unlabelled = expert_batch_source(self.annotator.unlabelled, self.config.preferences,
                                                  self.annotator.predicted)
            self.unlabelled_rows = preference_rows(self.unlabelled.pref, self.n)

    def sample(self, sampler: torch.Generator) -> Batch:
        size, n = self.config.batch_size, self.n
        if self.unlabelled is None:
            return sample_balanced(self.labelled, size, n, sampler, self.labelled_rows)
        if self.config.expert_mix == "pooled":
            return sample_balanced(Batch.cat(self.labelled, self.unlabelled), size, n, sampler)
        return Batch.cat(sample_balanced(self.labelled, size // 2, n, sampler, self.labelled_rows),
                         sample_balanced(self.unlabelled, size - size // 2, n, sampler, self.unlabelled_rows))


@dataclass
class Track:
    """One actor's periodic evaluations and the shortlist of its best (the trained one, with evaluate_trained)."""

    history: list = field(default_factory=list)
    shortlist: list = field(default_factory=list)  # {"step", "score", "actor"} of the best evaluations, best first


@dataclass
class RunState(Track):
    """What a checkpoint holds besides the networks, the buffer and the random generators: the evaluated actor's
    track (history, shortlist) and the run's counters."""

    step: int = 0
    episode: int = 0
    losses: list = field(default_factory=list)
    elapsed_before: float = 0.0  # training time of earlier calls on this run_dir
    resumed_from: int | None = None
    trained: Track | None = None  # evaluate_trained: the trained actor's evaluations beside the averaged one's


def _restore(path: Path, config: TrainConfig, data_digest, agent, buffer, sampler, rng, annotator,
             averaged) -> RunState:
    """Load ``path`` into the agent, buffer, generators and annotator, after checking it belongs to this run."""
    state = load_checkpoint(path)
    if state.get("demos", data_digest) != data_digest:  # absent in checkpoints written before it was kept
        raise ValueError(f"{path} was trained on other demonstrations (another file, or another regime of "
                         "the same file); use another run_dir, or the demonstrations it was started with.")
    written = {**TrainConfig(algo=config.algo).to_dict_json(), **json.loads(state["config"])}  # keys added later
    changed = _training_settings(written) != _training_settings(config.to_dict_json())
    extending = changed and _only_steps_grew(written, config)
    if changed and not extending:
        raise ValueError(f"{path} was written by a different configuration; use another run_dir "
                         f"(only a larger `steps` may continue a run).")
    agent.load_state_dict(state["agent"])
    buffer.load_state_dict(state["buffer"])
    if extending and buffer.size == written["steps"]:  # the old ring buffer was exactly full, never wrapped
        buffer.pos = buffer.size
    torch.set_rng_state(state["torch_rng"])
    sampler.set_state(state["sampler_rng"])
    rng.bit_generator.state = json.loads(state["numpy_rng"])
    if annotator is not None:
        annotator.load_state_dict(state["annotator"])
    if averaged is not None:
        averaged.load_state_dict(state["averaged_actor"])
    trained = state.get("trained")
    return RunState(step=int(state["step"]), episode=int(state["episode"]), history=json.loads(state["history"]),
                    losses=json.loads(state["losses"]),
                    shortlist=_written_shortlist(state),
                    elapsed_before=float(state.get("elapsed_s", 0.0)), resumed_from=int(state["step"]),
                    trained=Track(json.loads(trained["history"]), trained["shortlist"]) if trained else None)


def _checkpoint(path: Path, config: TrainConfig, data_digest, run: RunState, elapsed: float, agent, buffer,
                sampler, rng, annotator, averaged) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(path, {
        "config": json.dumps(config.to_dict(), sort_keys=True), "demos": data_digest, "step": run.step,
        "episode": run.episode, "agent": agent.state_dict(), "buffer": buffer.state_dict(),
        "torch_rng": torch.get_rng_state(), "sampler_rng": sampler.get_state(),
        "numpy_rng": json.dumps(rng.bit_generator.state), "history": json.dumps(run.history),
        "losses": json.dumps(run.losses), "elapsed_s": elapsed, "shortlist": run.shortlist,
        "annotator": annotator.state_dict() if annotator is not None else None,
        "averaged_actor": averaged.state_dict() if averaged is not None else None,
        "trained": None if run.trained is None else {"history": json.dumps(run.trained.history),
                                                      "shortlist": run.trained.shortlist}})


def _written_shortlist(state: dict) -> list:
    """A checkpoint's shortlist; checkpoints written before it was kept hold only the best evaluation."""
    if "shortlist" in state:
        return state["shortlist"]
    if state.get("best_actor") is None:
        return []
    return [{"step": state["best_step"], "score": state["best_score"], "actor": state["best_actor"]}]


def _act(agent, obs, preference) -> np.ndarray:
    with torch.inference_mode():  # acting needs no autograd bookkeeping
        return agent.actor.act(torch.as_tensor(obs, dtype=torch.float32)[None],
                               torch.as_tensor(preference, dtype=torch.float32)[None])[0].numpy()


def train(config: TrainConfig, demos: Demonstrations | None = None, run_dir=None, progress: bool = True,
          stop_after: int | None = None, score=None) -> TrainResult:
    """Train ``config.algo``; resume from ``run_dir/checkpoint.pt`` if it exists (see module docstring).

    ``score(history_row) -> float`` ranks the periodic evaluations; the actor of the best one is
    kept as ``best_actor`` (the paper's Table 5 reports "the best-performance model"), and the
    :data:`SHORTLIST` best as ``shortlist``.
    ``stop_after`` ends the call after that many steps of this call without a final checkpoint,
    as an interruption would (used by the tests of resume).
    """
    start_time = time.perf_counter()
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    sampler = torch.Generator().manual_seed(config.seed)
    W, algo = np.asarray(config.preferences), config.algo
    n = len(W)
    env = PreferenceEnv(make_env(config.env_id), W[0])  # checks ω against the env's number of objectives
    demos = learner_demos(config, demos)
    # Built after IQ's demonstrations are chosen (its inputs are standardized by them) and before the
    # annotator, whose network would otherwise take the agent's draws from the torch generator.
    agent = build_agent(config, env.observation_space, env.action_space, demos)
    averaged = copy.deepcopy(agent.actor).requires_grad_(False) if config.actor_average > 0 else None
    evaluated = agent.actor if averaged is None else averaged  # what the evaluations play and keep
    averaging = None if averaged is None else (list(averaged.parameters()), list(agent.actor.parameters()))
    annotator = None
    if algo == "moiq_pa":
        annotator = PreferenceAnnotator(demos, W, config.window, config.hidden, config.posterior_lr,
                                        config.posterior_batch, config.posterior_steps, config.posterior_keep,
                                        *observation_bounds(config, env.observation_space, demos))
    experts = ExpertRows(config, demos, annotator) if algo != "sac" else None
    buffer = ReplayBuffer(min(config.buffer_size, config.steps), env.observation_space.shape[0],
                          env.action_space.shape[0], env.reward_dim)

    data_digest = demos.digest() if demos is not None else None  # what the run learns from: file and regime
    ckpt_path = Path(run_dir) / "checkpoint.pt" if run_dir is not None else None
    if ckpt_path is not None and ckpt_path.exists():
        run = _restore(ckpt_path, config, data_digest, agent, buffer, sampler, rng, annotator, averaged)
    else:
        run = RunState(trained=Track() if config.evaluate_trained else None)
        if annotator is not None:
            for _ in range(config.posterior_pretrain):  # P̂ starts from the annotated demonstrations alone
                annotator.update(sampler)
    if experts is not None:
        experts.relabel()
    elapsed = lambda: run.elapsed_before + time.perf_counter() - start_time
    checkpoint = lambda: ckpt_path is not None and _checkpoint(ckpt_path, config, data_digest, run, elapsed(), agent,
                                                               buffer, sampler, rng, annotator, averaged)

    bar = tqdm(total=config.steps, initial=run.step, disable=not progress, desc=algo, unit="step")
    steps_this_call, last_ckpt = 0, run.step
    episode_obs, episode_act = [], []
    obs, done, pref = None, True, 0
    while run.step < config.steps and (stop_after is None or steps_this_call < stop_after):
        if (done or algo == "bc") and run.step - last_ckpt >= config.checkpoint_every:  # BC has no episodes
            checkpoint()
            last_ckpt = run.step
        info = {}
        if algo == "bc":  # behaviour cloning: no environment, one update per step
            info = agent.update(experts.sample(sampler))
        else:
            if done:  # Algorithm 1: episodes cycle through the training preferences
                pref = run.episode % n
                options = {"preference": W[pref], **({"random_start": True} if config.random_start else {})}
                obs, _ = env.reset(seed=int(rng.integers(2**31)), options=options)
                run.episode += 1
            if run.step < config.warmup:
                action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
            else:
                action = _act(agent, obs, W[pref])
            next_obs, _, terminated, truncated, step_info = env.step(action)
            buffer.add(obs, action, step_info["vector_reward"], next_obs, terminated, pref)
            episode_obs.append(obs)
            episode_act.append(action)
            obs, done = next_obs, terminated or truncated
            if done and annotator is not None:  # Algorithm 2: P̂ learns from the agent's own episodes too
                if run.step >= config.warmup:
                    annotator.add_agent_episode(episode_obs, episode_act, pref)
                if run.episode % config.posterior_every == 0:
                    annotator.update(sampler)
                    experts.relabel()
            if done:
                episode_obs, episode_act = [], []
            if run.step >= config.warmup:
                if algo == "sac":
                    info = agent.update(buffer.sample(config.batch_size, sampler))
                else:  # Eq. 8 is a sum of one objective per preference: each gets its share of ρ_π too
                    policy = sample_balanced(buffer.contents(), config.batch_size, n, sampler, buffer.preference_rows(n))
                    info = agent.update(experts.sample(sampler), policy)
        run.step += 1
        steps_this_call += 1
        bar.update(1)
        if info:
            _check_finite(info, run.step, config)
            if averaging:
                soft_update(*averaging, config.actor_average)
            if run.step % 1000 == 0:
                run.losses.append([run.step, info])
        if run.step % config.eval_every == 0 or run.step == config.steps:
            _evaluate(run, evaluated, config, annotator, score, run.step)
            if run.trained is not None:  # the same training, the actor being trained
                _evaluate(run.trained, agent.actor, config, annotator, score, run.step)
            bar.set_postfix(ret=", ".join(f"{r:.2f}" for r in run.history[-1]["scalar_return"]))
    bar.close()
    env.close()
    if run.step >= config.steps:
        checkpoint()
    result = lambda track, actor: TrainResult(
        config, agent, track.history, run.losses, elapsed(), run.resumed_from,
        track.shortlist[0]["step"] if track.shortlist else None,
        track.shortlist[0]["actor"] if track.shortlist else None, track.shortlist, actor)
    out = result(run, evaluated)
    if run.trained is not None:
        out.trained = result(run.trained, agent.actor)
    return out


def _evaluate(track: Track, actor, config: TrainConfig, annotator, score, step: int) -> None:
    """A periodic evaluation into the track's history; when ``score`` ranks rows, the actor joins the shortlist if
    it is among the :data:`SHORTLIST` best so far (a tie keeps the earlier one ahead)."""
    track.history.append(_eval_row(actor, config, step))
    if annotator is not None:
        track.history[-1]["posterior_accuracy"] = annotator.accuracy()
    if score is None:
        return
    value = float(score(track.history[-1]))
    if len(track.shortlist) < SHORTLIST or value > track.shortlist[-1]["score"]:
        weights = {k: v.clone() for k, v in actor.state_dict().items()}
        track.shortlist.append({"step": step, "score": value, "actor": weights})
        track.shortlist = sorted(track.shortlist, key=lambda c: -c["score"])[:SHORTLIST]
