"""Checks for the book's exercises: compare a student's function with the library's on random inputs.

The convention (Chapter 0): each exercise is three notebook cells, tagged ``exercise-stub`` (a
function that raises ``NotImplementedError``), ``exercise-solution`` (a reference, folded away in
the rendered book) and ``exercise-check`` (one call to a ``check_*`` function below); all three also
carry the tag ``exercise:<name>``. Each check raises :class:`ExerciseFailed` (an ``AssertionError``) with
one line naming the first input on which the answer is wrong, or saying that the stub is unanswered, and
returns the number of inputs it passed.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from .metrics import hypervolume, optimality_interval, pareto_filter


class ExerciseFailed(AssertionError):
    """A check's verdict on a student's answer: one line in a notebook, not a traceback.

    IPython shows an exception's ``_render_traceback_`` instead of its traceback, so a failed check reads
    ``✗ name: what is wrong`` under the cell (the student edition, Chapter 0)."""

    def _render_traceback_(self) -> list[str]:
        return [str(self)]


def exercise_check(label: str) -> Callable:
    """Turn a check's failures into one :class:`ExerciseFailed` line: an unsolved stub, or the first input on
    which the answer is wrong (its message on one line). Errors raised by the student's own code, such as a
    ``TypeError``, keep their traceback: it points at the student's line."""

    def decorate(check: Callable) -> Callable:
        @functools.wraps(check)
        def run(fn: Callable, *args, **kwargs) -> int:
            try:
                return check(fn, *args, **kwargs)
            except NotImplementedError:
                raise ExerciseFailed(f"✗ {label}: not answered yet. Replace the stub's `raise "
                                     "NotImplementedError` with your code, run that cell, then this one.") from None
            except ExerciseFailed:
                raise
            except AssertionError as wrong:
                raise ExerciseFailed(f"✗ {label}: " + " ".join(str(wrong).split())) from None

        return run

    return decorate


def _report(name: str, n: int) -> int:
    print(f"✓ {name}: your answer matches the reference on {n} random inputs.")
    return n


def random_front_2d(rng: np.random.Generator, n: int | None = None, concave: bool | None = None) -> np.ndarray:
    """A random two-objective Pareto front: n points with increasing first and decreasing second objective."""
    n = int(rng.integers(1, 9)) if n is None else n
    concave = bool(rng.integers(2)) if concave is None else concave
    x = np.sort(rng.uniform(0.0, 10.0, size=n))
    t = np.sort(rng.uniform(0.05, 1.0, size=n))
    y = -10.0 * (t**2 if concave else np.sqrt(t))
    return pareto_filter(np.stack([x, y], axis=1))


@exercise_check("optimality interval")
def check_optimality_interval(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 1.1: ``fn(front, i)`` returns (lo, hi) of ω₁ where point i is optimal, or None."""
    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        front = random_front_2d(rng)
        i = int(rng.integers(len(front)))
        expected = optimality_interval(front, i)
        got = fn(front.copy(), i)
        if expected is None:
            assert got is None, f"Trial {trial}: point {i} of\n{front}\nis never optimal, but you returned {got}."
        else:
            assert got is not None, f"Trial {trial}: point {i} of\n{front}\nis optimal on {expected}; you returned None."
            assert np.allclose(got, expected, atol=1e-7), (
                f"Trial {trial}: point {i} of\n{front}\nis optimal on {expected}; you returned {got}."
            )
    return _report("optimality interval", n_trials)


@exercise_check("2-D hypervolume")
def check_hypervolume_2d(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 1.2: ``fn(points, ref)`` returns the 2-D hypervolume (maximization) above ``ref``."""
    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        points = rng.uniform(-5.0, 10.0, size=(int(rng.integers(1, 12)), 2))
        if trial % 3 == 0:  # include exact fronts, duplicates and points that do not beat ref
            points = np.concatenate([random_front_2d(rng), points[:2], points[:1]])
        ref = rng.uniform(-12.0, 0.0, size=2)
        expected = hypervolume(points, ref)
        got = float(fn(points.copy(), ref.copy()))
        assert np.isclose(got, expected, rtol=1e-9, atol=1e-9), (
            f"Trial {trial}: hypervolume of\n{points}\nabove {ref} is {expected:.6f}; you returned {got:.6f}."
        )
    return _report("2-D hypervolume", n_trials)


@exercise_check("inverse soft Bellman operator")
def check_inverse_soft_bellman(fn: Callable, n_trials: int = 40, seed: int = 0) -> int:
    """Exercise 2.1: ``fn(mdp, Q, pi, alpha)`` returns (T^π Q)(s, a) of Eq. 3 for a scalar ``Q[s, a]``."""
    from .tabular import random_momdp
    from .tabular.soft_rl import inverse_soft_bellman

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        mdp = random_momdp(int(rng.integers(10_000)), n_states=int(rng.integers(2, 8)), n_actions=int(rng.integers(1, 5)),
                           reward_dim=1, gamma=float(rng.uniform(0.5, 0.99)), n_terminal=int(rng.integers(0, 2)))
        Q = rng.normal(size=(mdp.n_states, mdp.n_actions))
        pi = rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)
        alpha = float(rng.uniform(0.1, 2.0))
        expected = inverse_soft_bellman(mdp, Q, pi, alpha)
        got = np.asarray(fn(mdp, Q.copy(), pi.copy(), alpha), dtype=float)
        assert got.shape == expected.shape, f"Trial {trial}: expected shape {expected.shape}, got {got.shape}."
        assert np.allclose(got, expected, atol=1e-8), (
            f"Trial {trial} (γ = {mdp.gamma:.3f}, α = {alpha:.3f}, terminal = {mdp.terminal}): "
            f"largest error {np.abs(got - expected).max():.3g}. Remember V(s') = 0 at terminal states."
        )
    return _report("inverse soft Bellman operator", n_trials)


@exercise_check("ADMM reward update")
def check_admm_reward_update(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 3.1: ``fn(c, v, penalty, lam, low, high)`` solves one reward update of Eq. 5 in the box."""
    from .tabular.admm import reward_update_closed_form

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        shape = tuple(int(k) for k in rng.integers(1, 6, size=3))
        c, v = rng.normal(size=shape), rng.normal(size=shape) * 2
        penalty, lam = float(rng.uniform(0.05, 3.0)), float(rng.choice([0.0, rng.uniform(0, 2)]))
        low = float(rng.uniform(-2, 0))
        high = low + float(rng.uniform(0.1, 3))
        expected = reward_update_closed_form(c, v, penalty, lam, low, high)
        got = np.asarray(fn(c.copy(), v.copy(), penalty, lam, low, high), dtype=float)
        assert got.shape == expected.shape and np.allclose(got, expected, atol=1e-8), (
            f"Trial {trial} (ρ = {penalty:.3f}, λ = {lam:.3f}, box [{low:.2f}, {high:.2f}]): "
            f"largest error {np.abs(got - expected).max() if got.shape == expected.shape else 'shape'}."
        )
    return _report("ADMM reward update", n_trials)


@exercise_check("reached treasure")
def check_reached_treasure(fn: Callable, n_trials: int = 30, seed: int = 0) -> int:
    """Exercise 3.2: ``fn(dst, omega)`` returns the (row, col) of the treasure the ω-optimal policy reaches."""
    from .envs import make_dst, target_treasure

    rng = np.random.default_rng(seed)
    worlds = {(m, g): make_dst(m, g) for m in ("convex", "concave") for g in (0.9, 0.99)}
    for trial in range(n_trials):
        key = list(worlds)[trial % len(worlds)]
        w1 = float(rng.uniform(0.02, 0.98))
        omega = np.array([w1, 1.0 - w1])
        expected = target_treasure(worlds[key], omega)
        got = tuple(int(x) for x in fn(worlds[key], omega.copy()))
        assert got == expected, f"Trial {trial} ({key[0]} map, γ = {key[1]}, ω = {omega.round(3)}): {expected}, not {got}."
    return _report("reached treasure", n_trials)


@exercise_check("inverse soft Bellman on a batch")
def check_batch_inverse_bellman(fn: Callable, n_trials: int = 100, seed: int = 0) -> int:
    """Exercise 4.1: ``fn(q, v_next, done, gamma)`` returns the vector reward r = Q − γ(1 − done)V(s′).

    Arrays are numpy: ``q`` and ``v_next`` shaped (n, B, d) (every preference on the same rows),
    ``done`` (B,) of 0.0/1.0. Compared with :func:`moirl_lite.agents.inverse_soft_bellman`.
    """
    import torch

    from .agents.iq import inverse_soft_bellman

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        n, B, d = (int(x) for x in rng.integers(1, 6, size=3))
        q, v = rng.normal(size=(n, B, d)), rng.normal(size=(n, B, d))
        done = (rng.random(B) < 0.4).astype(float)
        gamma = float(rng.uniform(0.5, 1.0))
        expected = inverse_soft_bellman(torch.as_tensor(q), torch.as_tensor(v), torch.as_tensor(done), gamma).numpy()
        got = np.asarray(fn(q.copy(), v.copy(), done.copy(), gamma), dtype=float)
        assert got.shape == expected.shape, f"Trial {trial}: expected shape {expected.shape}, got {got.shape}."
        assert np.allclose(got, expected, atol=1e-9), (
            f"Trial {trial}: with done = {done} and γ = {gamma:.3f} the rewards differ "
            f"(largest gap {np.abs(got - expected).max():.3g}). Terminal rows do not bootstrap.")
    return _report("inverse soft Bellman on a batch", n_trials)


@exercise_check("consensus penalty")
def check_consensus_penalty(fn: Callable, n_trials: int = 100, seed: int = 0) -> int:
    """Exercise 4.2: ``fn(rewards, own)`` returns mean over rows of Σ_j ‖r_own − r_j‖₂ (Eq. 8's β term).

    ``rewards`` is numpy (n, B, d), ``own`` (B,) integer preference of each row.
    """
    import torch

    from .agents.iq import consensus_penalty

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        n, B, d = int(rng.integers(1, 5)), int(rng.integers(1, 7)), int(rng.integers(1, 4))
        rewards = rng.normal(size=(n, B, d))
        own = rng.integers(n, size=B)
        expected = float(consensus_penalty(torch.as_tensor(rewards), torch.as_tensor(own)))
        got = float(fn(rewards.copy(), own.copy()))
        assert np.isclose(got, expected, atol=1e-6), (
            f"Trial {trial}: n={n}, B={B}, d={d}: expected {expected:.6f}, got {got:.6f}. "
            f"The norm is Euclidean and not squared; average over rows, sum over preferences j.")
    return _report("consensus penalty", n_trials)


@exercise_check("NMI from a confusion matrix")
def check_nmi_from_confusion(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 5.1: ``fn(C)`` returns the NMI (arithmetic normalization, natural logs) of a confusion matrix.

    ``C[i, j]`` counts trajectories of preference i classified as j. Compared with
    :func:`moirl_lite.metrics.nmi` on the labels the matrix stands for.
    """
    from .metrics import nmi

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        k = int(rng.integers(2, 5))
        C = rng.integers(0, 6, size=(k, k)) * (rng.random((k, k)) < 0.7)
        C[np.arange(k), rng.permutation(k)] += rng.integers(1, 8, size=k)  # every class occurs
        true = np.repeat(np.arange(k), C.sum(1))
        pred = np.concatenate([np.repeat(np.arange(k), C[i]) for i in range(k)])
        expected = nmi(true, pred)
        got = float(fn(C.copy()))
        assert np.isclose(got, expected, atol=1e-9), (
            f"Trial {trial}: for C =\n{C}\nthe NMI is {expected:.6f}; you returned {got:.6f}.")
    return _report("NMI from a confusion matrix", n_trials)


@exercise_check("trajectory windows")
def check_trajectory_windows(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 5.2: ``fn(lengths, window)`` returns (episode, start, stop) rows covering each trajectory once.

    Compared with :func:`moirl_lite.agents.posterior.trajectory_windows` (``window=None``: one
    window per trajectory; otherwise consecutive windows from the start, the last one shorter).
    """
    from .agents.posterior import trajectory_windows

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        lengths = rng.integers(1, 40, size=int(rng.integers(1, 6)))
        window = None if trial % 5 == 0 else int(rng.integers(1, 15))
        expected = trajectory_windows(lengths, window)
        got = np.asarray(fn(lengths.copy(), window), dtype=np.int64).reshape(-1, 3)
        assert got.shape == expected.shape and np.array_equal(got, expected), (
            f"Trial {trial}: lengths {lengths.tolist()}, window {window}: expected\n{expected}\ngot\n{got}")
    return _report("trajectory windows", n_trials)


@exercise_check("Mo-Walker reward")
def check_walker_reward(fn: Callable, n_steps: int = 200, seed: int = 0) -> int:
    """Exercise 6.1: ``fn(x_velocity, action, healthy)`` returns Mo-Walker's vector reward (Appendix A.2).

    Compared with the reward the registered ``moirl_lite/MoWalker-v0`` returns on ``n_steps`` recorded
    steps of random actions (episodes restart when the walker falls, so unhealthy steps are included).
    """
    from .envs import MO_WALKER, make_env

    env = make_env(MO_WALKER)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    falls = 0
    for t in range(n_steps):
        a = rng.uniform(-1, 1, size=env.action_space.shape)
        _, r, terminated, truncated, info = env.step(a)
        got = np.asarray(fn(float(info["x_velocity"]), a.copy(), bool(env.unwrapped.is_healthy)), dtype=float)
        assert got.shape == (2,) and np.allclose(got, r, atol=1e-4), (
            f"Step {t} ({'healthy' if info['reward_survive'] else 'fallen'}): x_velocity {info['x_velocity']:.3f}, "
            f"action {np.round(a, 3).tolist()}: expected {np.round(r, 4).tolist()}, got {np.round(got, 4).tolist()}")
        if terminated or truncated:
            falls += 1
            env.reset(seed=seed + t)
    env.close()
    assert falls > 0, "the check should have seen a fall"
    return _report("Mo-Walker reward", n_steps)


@exercise_check("interquartile mean")
def check_iqm(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 6.2: ``fn(scores)`` returns the interquartile mean of a runs × tasks array (Appendix A.3)."""
    from .metrics import iqm

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        scores = rng.normal(size=(int(rng.integers(1, 8)), int(rng.integers(1, 6))))
        if trial % 4 == 0:
            scores[rng.integers(scores.shape[0]), rng.integers(scores.shape[1])] = 1e3  # an outlier
        expected, got = iqm(scores), float(fn(scores.copy()))
        assert np.isclose(got, expected), f"Trial {trial}: scores shaped {scores.shape}: expected {expected:.6f}, got {got:.6f}"
    return _report("interquartile mean", n_trials)


@exercise_check("the kept network")
def check_kept_success_rate(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 6.3: ``fn(success, episodes)`` returns the expected success rate of the network a k-episode
    evaluation keeps (most finished episodes, the first among equals)."""
    from .metrics import kept_success_rate

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        q = rng.uniform(size=int(rng.integers(1, 8)))
        if trial % 3 == 0:  # equal networks, and ones that never or always finish: ties decide
            q = rng.choice([0.0, 0.5, 1.0, float(q[0])], size=q.size)
        k = int(rng.integers(1, 13))
        expected, got = kept_success_rate(q, k), float(fn(q.copy(), k))
        assert np.isclose(got, expected, atol=1e-9), (
            f"Trial {trial}: success {np.round(q, 3).tolist()}, {k} episodes: expected {expected:.6f}, got {got:.6f}")
    return _report("the kept network", n_trials)


@exercise_check("each expert under each reward")
def check_expert_returns(fn: Callable, n_trials: int = 200, seed: int = 0) -> int:
    """Exercise 6.4: ``fn(rewards, episode, expert, n_experts)`` returns M[j, k], the mean over expert k's
    episodes of each episode's summed ``rewards[j]`` (:func:`moirl_lite.consensus.episode_returns`)."""
    from .consensus import episode_returns

    rng = np.random.default_rng(seed)
    for trial in range(n_trials):
        n = int(rng.integers(1, 5))
        expert = np.concatenate([np.arange(n), rng.integers(0, n, size=int(rng.integers(0, 6)))])
        expert = rng.permutation(expert)  # every expert has an episode, in any order
        lengths = rng.integers(1, 9, size=len(expert))  # unequal lengths: a mean per step is not a return
        episode = np.repeat(np.arange(len(expert)), lengths)
        rewards = rng.normal(size=(n, len(episode)))
        expected = episode_returns(rewards, episode, expert, n)
        got = np.asarray(fn(rewards.copy(), episode.copy(), expert.copy(), n), dtype=float)
        assert got.shape == expected.shape, f"Trial {trial}: expected shape {expected.shape}, got {got.shape}"
        assert np.allclose(got, expected, atol=1e-9), (
            f"Trial {trial}: episode lengths {lengths.tolist()}, experts {expert.tolist()}: expected "
            f"{np.round(expected, 3).tolist()}, got {np.round(got, 3).tolist()}")
    return _report("each expert under each reward", n_trials)
