"""DST-sized reward subproblem of Eq. 5: cvxpy rebuilt each time vs DPP re-solve vs the closed form.

Run: python benchmarks/bench_reward_subproblem.py   (prints times and ratios measured in this run)
"""

import time

import numpy as np

from moirl_lite.envs import make_dst
from moirl_lite.tabular.admm import RewardSubproblem, reward_update_closed_form


def per_call(fn, repeats: int) -> float:
    fn()  # warm-up (cvxpy compiles on the first solve)
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main(repeats: int = 20) -> None:
    dst = make_dst()
    shape = (dst.mdp.n_states, dst.mdp.n_actions, dst.mdp.reward_dim)
    rng = np.random.default_rng(0)
    c, v = rng.normal(size=shape), rng.normal(size=shape)
    kwargs = dict(penalty=1.0, lam=0.1, low=-1.0, high=1.0)
    reused = RewardSubproblem(shape, **kwargs)
    times = {
        "cvxpy, rebuilt every call": per_call(lambda: RewardSubproblem(shape, **kwargs).solve(c, v), repeats),
        "cvxpy, DPP re-solve": per_call(lambda: reused.solve(c, v), repeats),
        "closed form": per_call(lambda: reward_update_closed_form(c, v, **kwargs), repeats * 100),
    }
    base = times["cvxpy, rebuilt every call"]
    print(f"reward shape {shape}, {repeats} repeats")
    for name, t in times.items():
        print(f"{name:28s} {1e3 * t:9.3f} ms   {base / t:8.1f}x faster than rebuilt")


if __name__ == "__main__":
    main()
