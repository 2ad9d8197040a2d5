"""Rolling out policies: vector returns per preference, normalized return, the transfer sweep (Tables 2/3/5/6).

Taught in Chapter 4. A policy is anything with ``act(obs, ω) -> action``: a trained actor through
:func:`actor_policy`, or :func:`random_policy`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from .envs.preference import PreferenceEnv, make_env
from .metrics import expected_utility, hypervolume, normalized_return
from .preferences import validate_preference

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]


def actor_policy(actor, deterministic: bool = True) -> Policy:
    """Wrap an :class:`~moirl_lite.nets.Actor` as ``act(obs, ω)``; deterministic = tanh(mean)."""

    def act(obs, pref):
        with torch.inference_mode():  # no autograd bookkeeping: 10-15 % faster rollouts of a MuJoCo expert
            o = torch.as_tensor(obs, dtype=torch.float32)[None]
            w = torch.as_tensor(pref, dtype=torch.float32)[None]
            a = actor.mode(o, w) if deterministic else actor.sample(o, w)[0]
        return a[0].numpy()

    return act


def random_policy(action_space, seed: int = 0) -> Policy:
    """Uniformly random actions (the "random" end of the normalized return)."""
    rng = np.random.default_rng(seed)
    return lambda obs, pref: rng.uniform(action_space.low, action_space.high).astype(np.float32)


@dataclass
class Rollouts:
    """Episodes of one policy under one preference."""

    preference: np.ndarray
    vector_returns: np.ndarray  # (episodes, d), undiscounted
    lengths: np.ndarray
    paths: list  # observations of each episode, (length + 1, obs_dim)

    @property
    def scalar_returns(self) -> np.ndarray:
        return self.vector_returns @ self.preference

    @property
    def mean_vector_return(self) -> np.ndarray:
        return self.vector_returns.mean(0)


def rollout(policy: Policy, env_id: str, preference, episodes: int = 10, seed: int = 0,
            env_kwargs: dict | None = None, keep_paths: bool = False) -> Rollouts:
    """Run ``episodes`` episodes of ``policy`` under ω and record vector returns (and paths)."""
    env = PreferenceEnv(make_env(env_id, **(env_kwargs or {})), preference)
    w = env.preference
    returns, lengths, paths = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        path = [obs]
        while True:
            obs, _, terminated, truncated, info = env.step(policy(obs, w))
            path.append(obs)
            if terminated or truncated:
                returns.append(info["episode"]["vector_return"])
                lengths.append(info["episode"]["length"])
                break
        if keep_paths:
            paths.append(np.array(path))
    env.close()
    return Rollouts(w, np.array(returns), np.array(lengths), paths)


def record_frames(policy: Policy, env_id: str, preference, steps: int = 200, every: int = 4, seed: int = 0,
                  size: tuple[int, int] = (320, 240), camera: str | None = "track") -> tuple[np.ndarray, np.ndarray]:
    """Frames of one episode of ``policy`` under ω, for a GIF or a strip (Chapter 6's gaits).

    Renders every ``every``-th of the first ``steps`` steps off-screen (``rgb_array``; set
    ``MUJOCO_GL=egl`` on a machine without a display). Returns ``(frames, vector_return)`` with
    frames shaped ``(n, height, width, 3)`` and the vector return of the steps taken. ``camera`` names a
    camera of the model: every gymnasium locomotion robot has ``"track"``, which follows its centre of mass
    (HalfCheetah's default view does not, and a runner leaves the picture); ``None`` keeps the default view.
    """
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"  # headless: gymnasium would try GLFW first and fail without a display
    width, height = size
    view = {} if camera is None else {"camera_name": camera}
    env = PreferenceEnv(make_env(env_id, render_mode="rgb_array", width=width, height=height, **view), preference)
    obs, _ = env.reset(seed=seed)
    frames, total = [env.render()], np.zeros(env.reward_dim)
    for t in range(1, steps + 1):
        obs, _, terminated, truncated, info = env.step(policy(obs, env.preference))
        total += info["vector_reward"]
        if t % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    return np.stack(frames), total


def evaluate(policy: Policy, env_id: str, preferences, episodes: int = 10, seed: int = 10_000,
             keep_paths: bool = False) -> list[Rollouts]:
    """:func:`rollout` for each preference (evaluation seeds are disjoint from training seeds)."""
    return [rollout(policy, env_id, w, episodes, seed, keep_paths=keep_paths) for w in np.atleast_2d(preferences)]


def summarize(rolls: list[Rollouts]) -> dict:
    """Per-preference mean vector return, ωᵀ return and length of :func:`evaluate`'s output, as plain lists."""
    return {"vector_return": [r.mean_vector_return.tolist() for r in rolls],
            "scalar_return": [float(r.scalar_returns.mean()) for r in rolls],
            "length": [float(r.lengths.mean()) for r in rolls]}


def normalized_scores(scores, random_scores, expert_scores) -> np.ndarray:
    """Normalized return per preference, (R − R_random)/(R_expert − R_random), on ωᵀ-scalarized mean returns.

    The convention of the paper's Tables 2 and 5: 0 is random, 1 is the expert (the mean of its
    demonstrations).
    """
    return np.atleast_1d(normalized_return(scores, random_scores, expert_scores))


def transfer(policy: Policy, env_id: str, weights, ref, episodes: int = 10, seed: int = 20_000) -> dict:
    """The transfer sweep (paper Figure 3, Tables 3 and 6): mean vector return for each ω of ``weights``.

    Returns ``points`` (len(weights), d), the hypervolume of their non-dominated set with respect
    to ``ref`` and the expected utility (EUM) over ``weights``.
    """
    weights = np.array([validate_preference(w) for w in weights])
    points = np.array([rollout(policy, env_id, w, episodes, seed).mean_vector_return for w in weights])
    return {"weights": weights, "points": points, "hv": hypervolume(points, ref),
            "eum": expected_utility(points, weights)}
