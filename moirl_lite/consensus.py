"""Does a learned reward agree with every expert? The premise of reward consensus (paper Eq. 5/6), checked.

Eq. 5/6 ask for one vector reward under which each expert is optimal for its own ω. A learner's reward can be
read back on the demonstrations: MOIQ's critic gives r_j(s,a) = (T^π Q_j)(s,a) for each training preference j
(Eq. 3). Scoring every expert's demonstrations under every preference's scalarized reward ω_jᵀr_j gives an
n × n table; where the reward agrees with the experts, each row is largest on its own expert's column. The same
table from the environment's true reward says whether the true reward agrees with them as well. Taught in
Chapter 6.4.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from .agents.iq import consensus_penalty
from .demos import Demonstrations, collect_demonstrations, concatenate
from .envs import make_env
from .evaluate import actor_policy
from .train import build_agent, expert_batch_source, load_checkpoint
from .train_config import TrainConfig, config_from_dict

LEARNED_REWARD = ("moiq", "moiq_pa", "iq")


def episode_returns(scalar_rewards: np.ndarray, episode: np.ndarray, expert: np.ndarray, n_experts: int
                    ) -> np.ndarray:
    """M[j, k]: the mean over expert k's episodes of Σ_t of row j's per-step reward (Chapter 6.4).

    ``scalar_rewards`` is (n, T), e.g. ω_jᵀr_j(s_t, a_t) for every step t of the demonstrations; ``episode`` (T,)
    is each step's trajectory and ``expert`` (N,) each trajectory's expert, 0 ≤ k < ``n_experts``."""
    scalar_rewards, episode, expert = np.asarray(scalar_rewards, float), np.asarray(episode), np.asarray(expert)
    per_episode = np.stack([np.bincount(episode, weights=r, minlength=len(expert)) for r in scalar_rewards])
    if not set(range(n_experts)) <= set(expert.tolist()):
        raise ValueError(f"every expert 0..{n_experts - 1} needs at least one episode; got {sorted(set(expert))}.")
    return np.stack([per_episode[:, expert == k].mean(1) for k in range(n_experts)], axis=1)


def agrees(returns: np.ndarray) -> list[bool]:
    """For each preference j (row), whether its own expert's demonstrations score highest (Chapter 6.4)."""
    returns = np.asarray(returns)
    return [bool(np.argmax(row) == j) for j, row in enumerate(returns)]


def read_checkpoint(path) -> dict:
    """A training run folder's ``checkpoint.pt``, or a one-line error naming what the file is not (Chapter 6.4)."""
    try:
        state = load_checkpoint(Path(path))
    except Exception as err:  # torch raises pickle, zip and runtime errors alike for a file that is not one
        raise ValueError(f"{path}: not a training checkpoint ({type(err).__name__}).") from None
    if not isinstance(state, dict) or not {"config", "agent", "step"} <= set(state):
        raise ValueError(f"{path}: not a training checkpoint (it holds no config, agent and step).")
    return state


def learner_config(state: dict, source="the checkpoint") -> TrainConfig:
    """The configuration a training checkpoint (:func:`~moirl_lite.train.load_checkpoint`) was written by, if its
    learner has a reward to read: MOIQ, MOIQ-PA or IQ-Learn (Chapter 6.4)."""
    config = config_from_dict(json.loads(state["config"]), f"{source}'s configuration")
    if config.algo not in LEARNED_REWARD:
        raise ValueError(f"{source} is a {config.algo} run; only {', '.join(LEARNED_REWARD)} learn a reward.")
    return config


def load_learner(state: dict, config: TrainConfig, demos: Demonstrations):
    """The agent as the checkpoint ``state`` left it; ``demos`` rebuild its observation scaling (obs_norm;
    Chapter 6.4)."""
    if demos.env_id != config.env_id:
        raise ValueError(f"Demonstrations are from {demos.env_id!r}, the run is on {config.env_id!r}.")
    env = make_env(config.env_id)
    agent = build_agent(config, env.observation_space, env.action_space, demos)
    env.close()
    agent.load_state_dict(state["agent"])
    return agent


def _scored(agent, demos: Demonstrations, W: np.ndarray, seed: int, limit: int, pad: bool = True):
    """(learned, true, consensus, reward_norm) of :func:`reward_check` on ``demos``, grouped by true preference;
    with ``pad`` and an absorbing state, each fall's steps left to ``limit`` earn ω_jᵀr_j(s_abs)."""
    expert = demos.preference_index(W, "preference")
    source = expert_batch_source(demos, W, episode_labels=expert)
    torch.manual_seed(seed)
    with torch.no_grad():
        batch, _, is_abs = agent.with_absorbing(source)
        rewards = agent.forward(batch, is_abs)[0][:, : len(source)]  # (n, T, d); absorbing rows dropped
        consensus = float(consensus_penalty(rewards, source.pref))
        own = rewards[source.pref, torch.arange(len(source))]
    scalar = torch.einsum("ntd,nd->nt", rewards, torch.as_tensor(W, dtype=rewards.dtype)).numpy()
    learned = episode_returns(scalar, demos.episode_index(), expert, len(W))
    if pad and agent.absorbing:
        left = steps_after_falls(demos, limit)
        learned += np.outer(absorbing_rewards(agent, W), [left[expert == k].mean() for k in range(len(W))])
    true = episode_returns((demos.reward.astype(np.float64) @ W.T).T, demos.episode_index(), expert, len(W))
    return learned, true, consensus, float(own.norm(dim=-1).mean())


def absorbing_rewards(agent, W: np.ndarray) -> np.ndarray:
    """ω_jᵀ r_j(s_abs) = (1 − γ)·ω_jᵀQ(s_abs, ω_j) per preference: what each step after a fall earns (DAC;
    Eq. 3 at the absorbing state, Chapter 4; used in Chapter 6.4)."""
    with torch.no_grad():
        q_abs = agent.critic.absorbing_value(torch.as_tensor(W, dtype=torch.float32)).double().numpy()
    return (1 - agent.gamma) * (q_abs * W).sum(-1)


def time_limit(env_id: str) -> int | None:
    """The environment's registered episode limit (gymnasium's TimeLimit), None where it has none (Chapter 6.4)."""
    env = make_env(env_id)
    limit = env.spec.max_episode_steps if env.spec is not None else None
    env.close()
    return limit


def steps_after_falls(demos: Demonstrations, limit: int) -> np.ndarray:
    """Per trajectory, the steps left to the time limit ``limit`` after it fell; 0 where it ran out of time
    (Chapter 6.4)."""
    fell = demos.terminated[demos.starts + demos.lengths - 1]  # only a last step may end a trajectory
    return np.where(fell, limit - demos.lengths, 0)


def reward_check(agent, demos: Demonstrations, preferences, seed: int = 0, policy_episodes: int = 0) -> dict:
    """Every expert's demonstrations under the learned and the true reward of every preference (Eq. 5/6's premise).

    ``preferences`` are the agent's training preferences; each demonstration's expert is the row of its true
    ``preference``. Returns ``learned`` and ``true`` (n × n, :func:`episode_returns`), which rows each agrees
    with (:func:`agrees`), and ``consensus``, the β term of Eq. 6 (Σ_j ‖r_own − r_j‖₂) averaged over the
    demonstrations' steps, beside ``reward_norm``, the mean ‖r_own‖₂, for scale. V(s′) uses one sample of π.
    Where the agent has an absorbing state, a trajectory that falls after L steps also earns (H − L)·ω_jᵀr_j(s_abs)
    under the learned reward, H the environment's time limit: the steps it no longer plays, as DAC values them.

    With ``policy_episodes`` > 0 the agent's own actor (its mean action) also plays that many episodes per
    preference from the reset seeds ``seed``, ``seed + 1``, ...: ``policy_learned`` and ``policy_true`` are
    their mean returns under ω_j's learned and true reward, ``policy_length`` their mean length. A policy that
    scores above its expert under the learned reward exploits it; one below it has not learned to maximize it."""
    W = np.asarray(preferences, dtype=np.float64)
    limit = time_limit(demos.env_id) or int(demos.lengths.max())
    learned, true, consensus, norm = _scored(agent, demos, W, seed, limit)
    out = {"preferences": W.tolist(), "learned": learned.tolist(), "true": true.tolist(),
           "learned_agrees": agrees(learned), "true_agrees": agrees(true), "consensus": consensus, "reward_norm": norm}
    if policy_episodes > 0:
        act = actor_policy(agent.actor)
        plays = concatenate(*(collect_demonstrations(act, demos.env_id, w, policy_episodes, seed) for w in W))
        mine, theirs, _, _ = _scored(agent, plays, W, seed, limit)
        out.update(policy_learned=np.diag(mine).tolist(), policy_true=np.diag(theirs).tolist(),
                   policy_length=plays.lengths.reshape(len(W), policy_episodes).mean(1).tolist(),
                   policy_episodes=policy_episodes)
    return out
