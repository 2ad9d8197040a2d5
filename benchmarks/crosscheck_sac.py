"""Does a maintained SAC learn where ours did not? SBX's or Stable-Baselines3's SAC on one of Chapter 6's tasks,
with the settings of our experts, scored as our experts are (Chapter 6.2, issue 27).

    python benchmarks/crosscheck_sac.py [--task ant] [--preference 0.9,0.1] [--steps 100000] [--impl sbx]
        [--reward gymnasium] [--results results/bench/sac_crosscheck_ant.json]

Our Mo-Ant experts (``configs/mujoco/expert_legged.json``: 256×256, batch 256, learning rate 3e-4, 5 000 random
steps, a learned temperature starting at 0.2 with target entropy −|A|, τ = 0.005, γ = 0.99, one update per step)
kept the network of step 5 000 and never walked in 300 k steps. This trains the other library's SAC with those
settings on the same ``PreferenceEnv`` and, every ``--eval-every`` steps, plays its mean action for
``--episodes`` episodes from the reset seeds our evaluations use, recording ωᵀR, the vector return, the length
and the forward speed. If it walks where ours stood, the fault is in our SAC; if it stands too, in the task
or the budget. ``--reward gymnasium`` trains on the robot's own gymnasium reward instead of ωᵀr (Ant-v5:
v_x + 1 − 0.5‖a‖² − contact cost) and still scores ωᵀR: if SAC walks on that reward and not on ωᵀr, the
fault is in the task's reward. SB3 and SBX are optional (``pip install -r requirements-bench.txt``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PERIODIC_SEED = 10_000  # the first reset seed of our periodic evaluations (moirl_lite.evaluate.evaluate)
GYMNASIUM_TERMS = ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")  # v5's reward, in info


def gymnasium_reward(env):
    """``env`` trained on the gymnasium robot's own reward (the sum of its v5 terms), not on ωᵀr."""
    import gymnasium as gym

    class GymnasiumReward(gym.Wrapper):
        def step(self, action):
            obs, _, terminated, truncated, info = self.env.step(action)
            return obs, float(sum(info.get(k, 0.0) for k in GYMNASIUM_TERMS)), terminated, truncated, info

    return GymnasiumReward(env)


def one_thread() -> None:
    """One thread for every library, set before any of them starts its pools."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")


def evaluate(model, env, episodes: int, first_seed: int) -> dict:
    """The mean action for ``episodes`` episodes, reset seeds ``first_seed + k`` (as our periodic evaluations)."""
    import numpy as np

    vectors, lengths = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=first_seed + k)
        total, n, done = 0.0, 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
            total, n, done = total + info["vector_reward"], n + 1, terminated or truncated
        vectors.append(total)
        lengths.append(n)
    vectors, lengths = np.array(vectors), np.array(lengths)
    return {"vector_return": vectors.mean(0).tolist(), "scalar_return": float((vectors @ env.preference).mean()),
            "length": float(lengths.mean()), "speed": float(((vectors[:, 0] - lengths) / lengths).mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="ant")
    ap.add_argument("--preference", default="0.9,0.1")
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--impl", choices=["sbx", "sb3"], default="sbx")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-every", type=int, default=5_000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--reward", choices=["preference", "gymnasium"], default="preference",
                    help="train on ωᵀr (default) or on the robot's own gymnasium reward; both are scored by ωᵀR")
    ap.add_argument("--results", help="write the learning curve here (JSON with provenance)")
    args = ap.parse_args()
    one_thread()
    sys.path.insert(0, str(ROOT))
    import numpy as np

    from moirl_lite.envs import LOCOMOTION
    from moirl_lite.envs.preference import PreferenceEnv, make_env
    from moirl_lite.provenance import git_commit, provenance, write_results

    if args.task not in LOCOMOTION:
        raise SystemExit(f"--task {args.task!r}: one of {', '.join(LOCOMOTION)}.")
    preference = np.array([float(v) for v in args.preference.split(",")])
    module = {"sbx": "sbx", "sb3": "stable_baselines3"}[args.impl]
    try:
        SAC = __import__(module, fromlist=["SAC"]).SAC
    except ImportError:
        raise SystemExit(f"{module} is not installed: pip install -r requirements-bench.txt") from None
    if args.impl == "sb3":
        import torch

        torch.set_num_threads(1)
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    env_id = LOCOMOTION[args.task][0]
    env, eval_env = (PreferenceEnv(make_env(env_id), preference) for _ in range(2))  # checks ω's length
    if args.reward == "gymnasium":
        env = gymnasium_reward(env)
    start, git, history = time.perf_counter(), git_commit(), []
    command = ["python", "benchmarks/crosscheck_sac.py", *sys.argv[1:]]

    def save(done: bool) -> None:
        """The curve so far, written atomically after every evaluation: a run cut short keeps its rows."""
        best = max(history, key=lambda row: row["scalar_return"])
        write_results(args.results, {"env_id": env_id, "preference": preference.tolist(), "reward": args.reward,
                                     "history": history, "best_step": best["step"], "complete": done},
                      provenance(vars(args), args.seed, time.perf_counter() - start, command, git=git))

    bar = tqdm(total=args.steps, desc=f"{args.impl} SAC {args.task}", unit="step", mininterval=30)

    class Evaluations(BaseCallback):
        def _on_step(self) -> bool:
            bar.update(1)
            if self.num_timesteps % args.eval_every == 0:
                row = {"step": self.num_timesteps, **evaluate(self.model, eval_env, args.episodes, PERIODIC_SEED)}
                history.append(row)
                bar.set_postfix(ret=f"{row['scalar_return']:.0f}", speed=f"{row['speed']:.2f}")
                if args.results:
                    save(done=False)
            return True

    model = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=args.steps, learning_starts=5_000,
                batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1, ent_coef="auto_0.2",
                policy_kwargs={"net_arch": [256, 256]}, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps, callback=Evaluations())
    bar.close()
    best = max(history, key=lambda row: row["scalar_return"])
    print(f"best at step {best['step']}: ωᵀR {best['scalar_return']:.0f}, {best['speed']:.2f} m/s; "
          f"fastest evaluation {max(row['speed'] for row in history):.2f} m/s")
    if args.results:
        save(done=True)


if __name__ == "__main__":
    main()
