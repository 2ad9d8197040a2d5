"""What an expert costs on each MuJoCo task here: our SAC's environment steps per second (Chapter 6, issue 27).

    python benchmarks/bench_tasks.py [--steps 1000] [--core 0] [--results results/bench/tasks.json]

Each task trains the experts' SAC (256×256, batch 256, one update per step) in fresh processes on one thread,
pinned to one core, measured by difference as in ``bench_throughput.py`` (start-up and the random warm-up
cancel). The table gives steps per second and the hours of one expert at the book's budget (300 k steps) and
at the paper's (1 M), and of a task's whole expert set at the paper's budget.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_throughput import ROOT, WARMUP, one_thread, run_child  # noqa: E402

TASKS = {  # task -> (environment, one expert preference, number of experts in the paper)
    "halfcheetah": ("mo-halfcheetah-v5", [0.9, 0.1], 3),
    "hopper": ("mo-hopper-v5", [0.8, 0.1, 0.1], 3),
    "walker": ("moirl_lite/MoWalker-v0", [0.9, 0.1], 3),
    "ant": ("moirl_lite/MoAnt-v0", [0.9, 0.1], 3),
    "humanoid": ("moirl_lite/MoHumanoid-v0", [0.6, 0.1, 0.1, 0.1, 0.1], 5),
}


def child(task: str, steps: int) -> None:
    import moirl_lite  # noqa: F401
    import torch

    from moirl_lite.config import tune_allocator
    from moirl_lite.train import TrainConfig, train

    torch.set_num_threads(1)
    tune_allocator()
    env_id, pref, _ = TASKS[task]
    config = TrainConfig(algo="sac", env_id=env_id, preferences=[pref], hidden=(256, 256), batch_size=256,
                         steps=steps, warmup=WARMUP, eval_every=10**9, eval_episodes=1, checkpoint_every=10**9)
    start = time.perf_counter()
    train(config, progress=False)
    print(json.dumps({"seconds": time.perf_counter() - start}))


def seconds(task: str, steps: int, core: int) -> float:
    return run_child(__file__, task, steps, core)["seconds"]


def table(rates: dict, meta: dict) -> str:
    rows = ["| task | observation size | SAC env steps/s | one expert, 300 k | one expert, 1 M | all experts, 1 M |",
            "|---|---|---|---|---|---|"]
    for task, (rate, obs_dim) in rates.items():
        n = TASKS[task][2]
        rows.append(f"| {task} | {obs_dim} | {rate:.1f} | {3e5 / rate / 3600:.1f} h | {1e6 / rate / 3600:.1f} h | "
                    f"{n} × {1e6 / rate / 3600:.1f} = {n * 1e6 / rate / 3600:.0f} h |")
    return "\n".join(rows) + (f"\n\nOne thread, one core, on {meta['cpu_model']} (torch's vector ISA "
                              f"{meta['torch_cpu_capability']}); {meta['steps']} training steps timed per task.\n")


def main() -> None:
    if len(sys.argv) >= 2 and sys.argv[1] == "--child":
        one_thread()
        child(sys.argv[2], int(sys.argv[3]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1000, help="training steps timed per task (B − A)")
    ap.add_argument("--core", type=int, default=min(os.sched_getaffinity(0)))
    ap.add_argument("--only", nargs="*", choices=list(TASKS))
    ap.add_argument("--results", help="also write the measurements to this JSON file (with provenance)")
    ap.add_argument("--markdown", help="also write the table as Markdown")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from moirl_lite.envs.preference import make_env
    from moirl_lite.provenance import git_commit, numerics, provenance, write_results

    start, git = time.perf_counter(), git_commit()
    rates, a = {}, WARMUP + 300
    for task in args.only or list(TASKS):
        rate = args.steps / (seconds(task, a + args.steps, args.core) - seconds(task, a, args.core))
        env = make_env(TASKS[task][0])
        rates[task] = (rate, int(env.observation_space.shape[0]))
        env.close()
        print(f"{task}: {rate:.1f} env steps/s", flush=True)
    text = table(rates, {**numerics(), "steps": args.steps})
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    if args.results:
        write_results(args.results, {"env_steps_per_s": {t: r for t, (r, _) in rates.items()},
                                     "obs_dim": {t: d for t, (_, d) in rates.items()}},
                      provenance(vars(args), 0, time.perf_counter() - start,
                                 ["python", "benchmarks/bench_tasks.py", *sys.argv[1:]], git=git))


if __name__ == "__main__":
    main()
