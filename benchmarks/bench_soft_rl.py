"""Soft RL on Deep Sea Treasure (γ = 0.99): soft value iteration vs soft policy iteration, same answer.

Run: python benchmarks/bench_soft_rl.py   (prints times and the ratio measured in this run)
"""

import time

import numpy as np

from moirl_lite.envs import make_dst
from moirl_lite.tabular.soft_rl import soft_policy_iteration, soft_value_iteration


def per_call(fn, repeats: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    mdp = make_dst("convex", 0.99).mdp
    reward = np.random.default_rng(0).uniform(-1, 1, size=(mdp.n_states, mdp.n_actions))
    alpha = 0.4
    vi = soft_value_iteration(mdp, reward, alpha, tol=1e-11)
    pi = soft_policy_iteration(mdp, reward, alpha)
    print(f"max |Q_VI − Q_PI| = {np.abs(vi.Q - pi.Q).max():.1e}; iterations: VI {vi.iterations}, PI {pi.iterations}")
    t_vi = per_call(lambda: soft_value_iteration(mdp, reward, alpha, tol=1e-11), 5)
    t_pi = per_call(lambda: soft_policy_iteration(mdp, reward, alpha), 50)
    print(f"soft value iteration  {1e3 * t_vi:8.2f} ms")
    print(f"soft policy iteration {1e3 * t_pi:8.2f} ms   ({t_vi / t_pi:.0f}x faster)")


if __name__ == "__main__":
    main()
