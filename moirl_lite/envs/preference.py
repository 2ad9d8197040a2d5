"""Vector rewards, preferences ω and scalarization ωᵀr for any multi-objective gymnasium env (paper Eq. 1).

:class:`PreferenceEnv` wraps an MO-Gymnasium-style environment (vector reward from ``step`` and a
``reward_space``). It keeps a preference ω, returns the scalar ωᵀr as the reward, puts the
vector in ``info["vector_reward"]`` and, when an episode ends, its vector return, scalarized
return and length in ``info["episode"]``. Taught in Chapter 4.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ..preferences import validate_preference


def make_env(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` after registering our environments and MO-Gymnasium's.

    Gymnasium's passive checker is off, as in ``mo_gymnasium.make``: it expects a scalar reward.
    """
    import mo_gymnasium  # noqa: F401  (registers the MO environments)

    from .continuous_dst import register_envs
    from .mujoco import register_envs as register_mujoco_envs

    register_envs()
    register_mujoco_envs()
    kwargs.setdefault("disable_env_checker", True)
    try:
        return gym.make(env_id, **kwargs)
    except gym.error.Error as err:  # unknown, malformed or deprecated ids: the user's input, so a ValueError
        raise ValueError(f"env_id {env_id!r}: not an environment this library knows ({type(err).__name__}).") from None


def reward_dim(env: gym.Env) -> int:
    """Number of objectives ``d`` of an MO env (the length of its vector reward)."""
    space = getattr(env.unwrapped, "reward_space", None)
    if space is None:
        raise ValueError(f"{env.spec.id if env.spec else env} has no reward_space: not a multi-objective env.")
    return int(np.prod(space.shape))


class PreferenceEnv(gym.Wrapper):
    """Scalarize an MO env by a preference ω on the simplex; ω can change at every reset.

    ``reset(options={"preference": ω})`` sets ω (validated against ``d``); the reward of ``step``
    is ``ωᵀr`` and ``info["vector_reward"]`` is r. At the end of an episode (terminated or
    truncated) ``info["episode"]`` holds ``vector_return`` (undiscounted), ``scalar_return`` and
    ``length``.
    """

    def __init__(self, env: gym.Env, preference):
        super().__init__(env)
        self.reward_dim = reward_dim(env)
        self.preference = validate_preference(preference, self.reward_dim)
        self._vector_return = np.zeros(self.reward_dim)
        self._length = 0

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        if "preference" in options:
            self.preference = validate_preference(options.pop("preference"), self.reward_dim)
        self._vector_return = np.zeros(self.reward_dim)
        self._length = 0
        return self.env.reset(seed=seed, options=options or None)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        vector = np.asarray(reward, dtype=np.float64).reshape(self.reward_dim)
        info = dict(info)
        info["vector_reward"] = vector
        self._vector_return += vector
        self._length += 1
        if terminated or truncated:
            info["episode"] = {
                "vector_return": self._vector_return.copy(),
                "scalar_return": float(self.preference @ self._vector_return),
                "length": self._length,
            }
        return obs, float(self.preference @ vector), terminated, truncated, info
