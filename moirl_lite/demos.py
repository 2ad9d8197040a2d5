"""Demonstrations on disk: one ``.npz`` format for every environment, validated on load. Chapter 4.

Why not Minari, the field's standard? Its episode format stores one scalar reward per step
and has no place for a preference label or an "annotated" flag, which are the point here; and
it would add an HDF5 stack to a CPU-only install. A flat ``.npz`` of plain arrays is readable
with ``numpy.load(..., allow_pickle=False)`` anywhere.

The file holds N trajectories of total length T, concatenated:

=================  ============  ==========  =====================================================
key                shape         dtype       meaning
=================  ============  ==========  =====================================================
format             ()            int64       format version, 1
env_id             ()            str         gymnasium id of the environment
obs, next_obs      (T, obs_dim)  float32     s_t and s_{t+1}
act                (T, act_dim)  float32     a_t
reward             (T, d)        float32     the vector reward r(s_t, a_t)
terminated         (T,)          bool        s_{t+1} is terminal (no bootstrap)
truncated          (T,)          bool        the episode was cut by the time limit at t
lengths            (N,)          int64       trajectory lengths, summing to T
preference         (N, d)        float64     the preference ω that produced each trajectory (truth)
label              (N, d)        float64     the preference an annotator gave it (may be wrong)
annotated          (N,)          bool        whether ``label`` may be used by a learner
=================  ============  ==========  =====================================================
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .preferences import validate_preferences

FORMAT_VERSION = 1
_DTYPES = {
    "obs": np.float32, "next_obs": np.float32, "act": np.float32, "reward": np.float32,
    "terminated": np.bool_, "truncated": np.bool_, "lengths": np.int64,
    "preference": np.float64, "label": np.float64, "annotated": np.bool_,
}


class DemoFileError(ValueError):
    """A demonstration file that is corrupt, incomplete or does not match what the caller expects."""


@dataclass
class Demonstrations:
    """Trajectories with vector rewards and preference labels (see the module docstring for fields)."""

    env_id: str
    obs: np.ndarray
    act: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    lengths: np.ndarray
    preference: np.ndarray
    label: np.ndarray
    annotated: np.ndarray

    def __post_init__(self):
        for name, dtype in _DTYPES.items():
            setattr(self, name, np.asarray(getattr(self, name), dtype=dtype))
        self.validate()

    @property
    def n_episodes(self) -> int:
        return len(self.lengths)

    @property
    def reward_dim(self) -> int:
        return self.reward.shape[1]

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)

    def episode_index(self) -> np.ndarray:
        """For every step, the index of the trajectory it belongs to (T,)."""
        return np.repeat(np.arange(self.n_episodes), self.lengths)

    def vector_returns(self) -> np.ndarray:
        """Undiscounted vector return of each trajectory, (N, d)."""
        return np.add.reduceat(self.reward.astype(np.float64), self.starts, axis=0)

    def fell(self) -> np.ndarray:
        """Whether each trajectory ended by termination, not by the time limit (N,): on the legged robots the torso
        leaving its healthy range (a fall; on Mo-Ant also a bounce above it), which Chapter 6's expert rule allows
        in at most one of an expert's 10 demonstrations."""
        return np.logical_or.reduceat(self.terminated, self.starts)

    def validate(self) -> None:
        """Raise :class:`DemoFileError` naming the first inconsistency found."""
        T = self.obs.shape[0] if self.obs.ndim == 2 else -1
        if self.obs.ndim != 2 or self.next_obs.shape != self.obs.shape:
            raise DemoFileError(f"obs {self.obs.shape} and next_obs {self.next_obs.shape} must be the same (T, obs_dim).")
        if self.act.ndim != 2 or self.act.shape[0] != T:
            raise DemoFileError(f"act has shape {self.act.shape}; expected ({T}, act_dim).")
        if self.reward.ndim != 2 or self.reward.shape[0] != T:
            raise DemoFileError(f"reward has shape {self.reward.shape}; expected ({T}, d).")
        for name in ("terminated", "truncated"):
            if getattr(self, name).shape != (T,):
                raise DemoFileError(f"{name} has shape {getattr(self, name).shape}; expected ({T},).")
        if self.lengths.ndim != 1 or np.any(self.lengths <= 0) or self.lengths.sum() != T:
            raise DemoFileError(f"lengths must be positive and sum to the {T} steps; got sum {self.lengths.sum()}.")
        if len(self.lengths) == 0:
            raise DemoFileError("holds no trajectories.")
        last = np.zeros(T, dtype=bool)
        last[np.cumsum(self.lengths) - 1] = True
        for name in ("terminated", "truncated"):
            early = np.flatnonzero(getattr(self, name) & ~last)
            if len(early):
                raise DemoFileError(f"{name} is set at step {early[0]}, inside a trajectory: an episode ends only at its "
                                    "last step (lengths and flags disagree).")
        if np.any(self.terminated & self.truncated):
            raise DemoFileError("a step is both terminated and truncated.")
        N, d = len(self.lengths), self.reward.shape[1]
        for name in ("preference", "label"):
            value = getattr(self, name)
            if value.shape != (N, d):
                raise DemoFileError(f"{name} has shape {value.shape}; expected ({N}, {d}): one ω per trajectory, "
                                    f"as many entries as the reward has objectives.")
            try:
                validate_preferences(value, d)
            except ValueError as err:
                raise DemoFileError(f"{name}: {err}") from None
        if self.annotated.shape != (N,):
            raise DemoFileError(f"annotated has shape {self.annotated.shape}; expected ({N},).")
        for name in ("obs", "act", "reward", "next_obs"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise DemoFileError(f"{name} holds NaN or infinite values.")

    def digest(self) -> str:
        """SHA-256 (16 hex digits) of every array: equal exactly when two sets hold the same data and labels."""
        import hashlib

        h = hashlib.sha256(self.env_id.encode())
        for f in fields(self):
            if f.name != "env_id":
                h.update(f.name.encode())
                h.update(np.ascontiguousarray(getattr(self, f.name)).tobytes())
        return h.hexdigest()[:16]

    def save(self, path) -> Path:
        """Write the demonstrations to ``path`` (``.npz``), atomically; returns the path written."""
        from .files import atomic_path

        path = Path(path)
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "env_id"}
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, format=np.int64(FORMAT_VERSION), env_id=np.str_(self.env_id), **arrays)
        return path

    @classmethod
    def load(cls, path, env_id: str | None = None, reward_dim: int | None = None,
             obs_dim: int | None = None, act_dim: int | None = None) -> Demonstrations:
        """Read and validate a file written by :meth:`save` (``allow_pickle=False``).

        Raises :class:`DemoFileError` naming the problem if the file is unreadable, misses a key,
        has a wrong dtype or shape, or does not match the ``env_id``/dimensions the caller expects.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except FileNotFoundError:
            raise DemoFileError(f"{path}: no such demonstration file.") from None
        except IsADirectoryError:
            raise DemoFileError(f"{path}: is a folder, not a demonstration file.") from None
        except Exception as err:  # numpy, zipfile and zlib raise many kinds of error for bytes that are not an .npz
            raise DemoFileError(f"{path}: not a readable demonstration file ({type(err).__name__}: "
                                f"{' '.join(str(err).split())[:160]}).") from None
        missing = sorted({"format", "env_id", *_DTYPES} - set(arrays))
        if missing:
            raise DemoFileError(f"{path}: missing {', '.join(missing)}.")
        if arrays["format"].shape != () or arrays["format"].dtype.kind not in "iu":
            raise DemoFileError(f"{path}: format must be a single integer.")
        if arrays["env_id"].shape != () or arrays["env_id"].dtype.kind != "U":
            raise DemoFileError(f"{path}: env_id must be a single string.")
        if int(arrays["format"]) != FORMAT_VERSION:
            raise DemoFileError(f"{path}: format version {int(arrays['format'])}, this library reads {FORMAT_VERSION}.")
        for name, dtype in _DTYPES.items():
            if arrays[name].dtype != dtype:
                raise DemoFileError(f"{path}: {name} has dtype {arrays[name].dtype}, expected {np.dtype(dtype)}.")
        file_env = str(arrays["env_id"])
        if env_id is not None and file_env != env_id:
            raise DemoFileError(f"{path}: demonstrations are from {file_env!r}, not {env_id!r}.")
        try:
            demos = cls(env_id=file_env, **{k: arrays[k] for k in _DTYPES})
        except DemoFileError as err:
            raise DemoFileError(f"{path}: {err}") from None
        for name, want, have in (("reward dimension", reward_dim, demos.reward_dim),
                                 ("observation size", obs_dim, demos.obs.shape[1]),
                                 ("action size", act_dim, demos.act.shape[1])):
            if want is not None and want != have:
                raise DemoFileError(f"{path}: {name} is {have}, expected {want}.")
        return demos

    def select(self, episodes) -> Demonstrations:
        """A new set holding only the given trajectory indices (in that order)."""
        episodes = np.asarray(episodes, dtype=np.int64)
        steps = np.concatenate([np.arange(s, s + n) for s, n in zip(self.starts[episodes], self.lengths[episodes])])
        per_step = {k: getattr(self, k)[steps] for k in ("obs", "act", "reward", "next_obs", "terminated", "truncated")}
        per_ep = {k: getattr(self, k)[episodes] for k in ("lengths", "preference", "label", "annotated")}
        return Demonstrations(env_id=self.env_id, **per_step, **per_ep)

    def preference_index(self, preferences, which: str = "label") -> np.ndarray:
        """For every trajectory, the row of ``preferences`` equal to its ``label`` (or ``preference``)."""
        W = np.asarray(preferences, dtype=np.float64)
        values = getattr(self, which)
        match = np.all(np.isclose(values[:, None, :], W[None, :, :], atol=1e-9), axis=-1)
        if not np.all(match.any(1)):
            bad = values[~match.any(1)][0].tolist()
            raise ValueError(f"Trajectory {which} {bad} is not among the training preferences {W.tolist()}.")
        return match.argmax(1)


def concatenate(*sets: Demonstrations) -> Demonstrations:
    """Join demonstration sets from the same environment."""
    if len({s.env_id for s in sets}) != 1:
        raise ValueError(f"Cannot join demonstrations from different envs: {sorted({s.env_id for s in sets})}.")
    keys = [f.name for f in fields(Demonstrations) if f.name != "env_id"]
    return Demonstrations(env_id=sets[0].env_id, **{k: np.concatenate([getattr(s, k) for s in sets]) for k in keys})


def collect_demonstrations(policy, env_id: str, preference, episodes: int = 10, seed: int = 0,
                           annotated: bool = True) -> Demonstrations:
    """Roll out ``policy(obs, ω)`` for ``episodes`` episodes under ω and record them (labels = ω).

    This is how the paper's demonstrations are made (A.7: 10 per preference from SAC experts).
    """
    from .envs.preference import PreferenceEnv, make_env

    env = PreferenceEnv(make_env(env_id), preference)
    w = env.preference
    steps = {k: [] for k in ("obs", "act", "reward", "next_obs", "terminated", "truncated")}
    lengths = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        length = 0
        while True:
            act = np.asarray(policy(obs, w), dtype=np.float32)
            next_obs, _, terminated, truncated, info = env.step(act)
            truncated = truncated and not terminated  # a fall on the time limit's last step is still a fall
            for k, v in (("obs", obs), ("act", act), ("reward", info["vector_reward"]), ("next_obs", next_obs),
                         ("terminated", terminated), ("truncated", truncated)):
                steps[k].append(v)
            obs, length = next_obs, length + 1
            if terminated or truncated:
                break
        lengths.append(length)
    env.close()
    N = len(lengths)
    return Demonstrations(env_id=env_id, **{k: np.array(v) for k, v in steps.items()}, lengths=np.array(lengths),
                          preference=np.tile(w, (N, 1)), label=np.tile(w, (N, 1)),
                          annotated=np.full(N, annotated))
