"""Training throughput on Mo-HalfCheetah: our SAC and MOIQ against Stable-Baselines3's and SBX's SAC (Chapter 0).

    python benchmarks/bench_throughput.py [--steps 3000] [--rounds 2] [--core 0] [--results results/bench/throughput.json]

Every implementation trains SAC on the same environment, ``PreferenceEnv(mo-halfcheetah-v5, ω = [0.9, 0.1])``,
with the same settings: 256×256 networks, batch 256, one update per environment step, 1 000 random steps first.
Each run is a fresh process on one thread, pinned to one core, and the implementations alternate round by round
so that drift on a shared machine falls on all of them alike; the best of the rounds is reported. ``--before
COMMIT`` adds our SAC as that commit had it, from a temporary git worktree.

Environment steps per second are measured by difference: one process trains to A = warm-up + 500 steps, another
to B = A + ``--steps``, and ``(B − A) / (t_B − t_A)`` is the rate of the training phase alone. Start-up, the
random warm-up, JAX's compilation and the final evaluation cancel in the subtraction.

MOIQ is ours only (three preferences, the absorbing state, the demonstrations of ``data/mujoco/halfcheetah``), at
the learners' width (128×128, what Chapter 6 trains) and at the experts' (256×256). The per-update times at the
end are the ratios the throughput issue asks for: MOIQ's update against one SAC update.

SB3 and SBX are optional (``pip install -r requirements-bench.txt``); a missing one is skipped with a line that
says so. ``--markdown FILE`` writes the table Chapter 0 includes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV_ID, PREFS = "mo-halfcheetah-v5", [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
WARMUP = 1000
IMPLEMENTATIONS = {  # name -> (module it needs, what it is)
    "ours SAC": ("torch", "moirl_lite.train(algo='sac')"),
    "ours SAC (before)": ("torch", "moirl_lite.train(algo='sac') at the --before commit"),
    "SB3 SAC": ("stable_baselines3", "Stable-Baselines3 SAC (torch)"),
    "SBX SAC": ("sbx", "SBX SAC (Stable-Baselines-Jax)"),
    "ours MOIQ 128": ("torch", "moirl_lite.train(algo='moiq'), 3 preferences, 128×128"),
    "ours MOIQ 256": ("torch", "moirl_lite.train(algo='moiq'), 3 preferences, 256×256"),
    "ours GAIL": ("stable_baselines3", "moirl_lite.agents.gail.train_gail (SB3 PPO, 100×100), one preference"),
    "ours InfoGAIL": ("stable_baselines3", "moirl_lite.agents.gail.train_infogail (SB3 PPO, 100×100), 3 codes"),
    "ours Ess-InfoGAIL": ("stable_baselines3", "moirl_lite.agents.gail.train_ess_infogail, 3 codes, low annotation"),
    "ours GAIL-SAC": ("torch", "moirl_lite.train(algo='gail_sac'), configs/mujoco/gail_sac.json, one preference"),
}


def one_thread() -> None:
    """One thread for every library, set before any of them starts its pools."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")


def run_ours(name: str, steps: int) -> float:
    import moirl_lite  # noqa: F401  (numerics mode before the first matrix product)
    import torch

    from moirl_lite.demos import Demonstrations
    from moirl_lite.train import TrainConfig, train

    torch.set_num_threads(1)
    try:
        from moirl_lite.config import tune_allocator
    except ImportError:  # --before: a commit older than the allocator setting
        pass
    else:
        tune_allocator()  # what the CLI does for every training run
    quiet = {"steps": steps, "warmup": WARMUP, "eval_every": 10**9, "eval_episodes": 1, "checkpoint_every": 10**9}
    demos = Demonstrations.load(ROOT / "data/mujoco/halfcheetah/demos.npz")
    if name.startswith("ours SAC"):
        config, demos = TrainConfig(algo="sac", env_id=ENV_ID, preferences=PREFS[:1], hidden=(256, 256),
                                    batch_size=256, **quiet), None
    elif name == "ours GAIL-SAC":
        learner = json.loads((ROOT / "configs/mujoco/gail_sac.json").read_text())
        config = TrainConfig(**{**learner, **quiet, "env_id": ENV_ID, "preferences": PREFS[:1]})
    else:
        learner = json.loads((ROOT / "configs/mujoco/moiq.json").read_text())
        learner.update(quiet, hidden=[int(name.split()[-1])] * 2, env_id=ENV_ID, preferences=PREFS)
        config = TrainConfig(**learner)
    start = time.perf_counter()
    train(config, demos, progress=False)
    return time.perf_counter() - start


def run_stable_baselines(name: str, steps: int) -> float:
    import numpy as np

    from moirl_lite.envs.preference import PreferenceEnv, make_env

    if name == "SB3 SAC":
        import torch
        from stable_baselines3 import SAC

        torch.set_num_threads(1)
    else:
        from sbx import SAC
    env = PreferenceEnv(make_env(ENV_ID), np.array(PREFS[0]))
    model = SAC("MlpPolicy", env, batch_size=256, buffer_size=steps, learning_starts=WARMUP, train_freq=1,
                gradient_steps=1, policy_kwargs={"net_arch": [256, 256]}, seed=0, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return time.perf_counter() - start


def run_gail(name: str, steps: int) -> tuple[float, int]:
    """GAIL on [0.9, 0.1]'s demonstrations, or InfoGAIL / Ess-InfoGAIL (low annotation) on all three
    preferences', rollouts of 2 048 steps; returns the seconds and the steps taken (``steps`` rounded up to
    whole rollouts)."""
    import moirl_lite  # noqa: F401
    import torch

    from moirl_lite.agents.gail import GAILConfig, train_ess_infogail, train_gail, train_infogail
    from moirl_lite.annotation import apply_regime
    from moirl_lite.demos import Demonstrations

    torch.set_num_threads(1)
    demos = Demonstrations.load(ROOT / "data/mujoco/halfcheetah/demos.npz")
    config = GAILConfig(steps=steps, rollout=2048, time_limit=1000)
    start = time.perf_counter()
    if name == "ours GAIL":
        ppo, _ = train_gail(ENV_ID, PREFS[0], demos, config)
    elif name == "ours InfoGAIL":
        ppo = train_infogail(ENV_ID, PREFS, demos, config)[0]
    else:
        ppo = train_ess_infogail(ENV_ID, PREFS, apply_regime(demos, "low"), config)[0]
    return time.perf_counter() - start, ppo.num_timesteps


def child(name: str, steps: int) -> None:
    if "GAIL" in name and name != "ours GAIL-SAC":
        seconds, steps = run_gail(name, steps)
    else:
        seconds = run_ours(name, steps) if name.startswith("ours") else run_stable_baselines(name, steps)
    print(json.dumps({"seconds": seconds, "steps": steps}))


def run_child(script: str, name: str, steps: int, core: int, code: Path = ROOT) -> dict:
    """``script --child NAME STEPS`` in a fresh process pinned to ``core``; the JSON its last line prints."""
    env = {**os.environ, "PYTHONPATH": str(code)}
    done = subprocess.run([*pinned(core), sys.executable, script, "--child", name, str(steps)], env=env,
                          capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise SystemExit(f"{name} ({steps} steps) failed: {(done.stderr.strip().splitlines() or ['?'])[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def timed(name: str, steps: int, core: int, code: Path = ROOT) -> tuple[float, int]:
    """Seconds and environment steps of one fresh training process."""
    out = run_child(__file__, name, steps, core, code)
    return out["seconds"], out.get("steps", steps)


def worktree(commit: str) -> Path:
    """A checkout of ``commit`` beside this one, removed when the benchmark ends."""
    import atexit
    import tempfile

    path = Path(tempfile.mkdtemp(prefix="bench_before_")) / "tree"
    subprocess.run(["git", "worktree", "add", "--detach", str(path), commit], cwd=ROOT, check=True, capture_output=True)
    atexit.register(lambda: subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=ROOT,
                                           capture_output=True))
    return path


def pinned(core: int) -> list[str]:
    """The command prefix that runs a process on ``core`` (nothing where ``taskset`` is missing)."""
    from shutil import which

    return ["taskset", "-c", str(core)] if which("taskset") else []


def update_times(repeats: int) -> dict:
    """Milliseconds per update on Mo-HalfCheetah's shapes: SAC 256×256 (batch 256) and MOIQ over 3 preferences
    (256 expert + 256 policy rows, absorbing state) at 128×128 and 256×256."""
    import moirl_lite  # noqa: F401
    import torch

    from moirl_lite.agents import MOIQ, SAC
    from moirl_lite.config import tune_allocator

    torch.set_num_threads(1)
    tune_allocator()
    torch.manual_seed(0)

    from bench_numerics import ms_per_call, random_batch  # this folder's shared timing helpers

    batch = lambda rows, n_prefs, seed: random_batch(rows, 17, 6, seed, n_prefs)
    per_call = lambda fn: ms_per_call(fn, repeats, warmup=10)

    sac, sac_batch = SAC(17, 6, PREFS[:1], hidden=(256, 256)), batch(256, 1, 1)
    expert, policy = batch(256, 3, 2), batch(256, 3, 3)
    out = {"sac_256": per_call(lambda: sac.update(sac_batch))}
    for width in (128, 256):
        moiq = MOIQ(17, 6, PREFS, beta=5.0, hidden=(width, width), absorbing=True)
        out[f"moiq_{width}"] = per_call(lambda: moiq.update(expert, policy))
    return out


def table(best: dict, updates: dict, meta: dict, before: str | None = None) -> str:
    rows = ["| implementation | env steps/s | against SBX | against SB3 |", "|---|---|---|---|"]
    for name, rate in best.items():
        ratio = lambda ref: f"{rate / best[ref]:.2f}×" if ref in best and "SAC" in name else "–"
        label = IMPLEMENTATIONS[name][1].replace("the --before commit", f"commit {before}") if before else IMPLEMENTATIONS[name][1]
        rows.append(f"| {label} | {rate:.1f} | {ratio('SBX SAC')} | {ratio('SB3 SAC')} |")
    sac = updates["sac_256"]
    rows += ["", "| update | ms | against one SAC update |", "|---|---|---|",
             f"| SAC, 256×256, batch 256 | {sac:.2f} | 1.00× |"]
    rows += [f"| MOIQ, 3 preferences, {w}×{w}, 256 + 256 rows | {updates[f'moiq_{w}']:.2f} | "
             f"{updates[f'moiq_{w}'] / sac:.2f}× |" for w in (128, 256)]
    return "\n".join(rows) + (f"\n\nMo-HalfCheetah, one thread, one core, on {meta['cpu_model']} (torch's vector ISA "
                              f"{meta['torch_cpu_capability']}); the best of {meta['rounds']} alternating rounds, "
                              f"{meta['steps']} training steps each.\n")


def main() -> None:
    if len(sys.argv) >= 2 and sys.argv[1] == "--child":
        one_thread()
        child(sys.argv[2], int(sys.argv[3]))
        return
    if len(sys.argv) >= 2 and sys.argv[1] == "--updates":
        one_thread()
        print(json.dumps(update_times(int(sys.argv[2]))))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000, help="training steps timed per run (B − A)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--core", type=int, default=min(os.sched_getaffinity(0)))
    ap.add_argument("--repeats", type=int, default=100, help="updates timed per update measurement")
    ap.add_argument("--only", nargs="*", choices=list(IMPLEMENTATIONS), help="measure these implementations only")
    ap.add_argument("--before", metavar="COMMIT", help="also time our SAC at this commit (a temporary git worktree)")
    ap.add_argument("--results", help="also write the measurements to this JSON file (with provenance)")
    ap.add_argument("--markdown", help="also write the table as Markdown (Chapter 0 includes results/bench/throughput.md)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from moirl_lite.provenance import git_commit, numerics, provenance, write_results

    start, git = time.perf_counter(), git_commit()  # before this run writes its own files
    names, code = [], {}
    if args.before:
        code["ours SAC (before)"] = worktree(args.before)
    wanted = args.only or [n for n in IMPLEMENTATIONS if n in code or "before" not in n]
    if "ours SAC (before)" in wanted and not args.before:
        raise SystemExit("ours SAC (before) needs --before COMMIT")
    for name in wanted:
        if find_spec(IMPLEMENTATIONS[name][0]) is None:
            print(f"skipped {name}: `{IMPLEMENTATIONS[name][0]}` is not installed (pip install -r requirements-bench.txt)")
        else:
            names.append(name)
    a = WARMUP + 500
    rounds = {name: [] for name in names}
    for r in range(args.rounds):
        for name in names:
            where = code.get(name, ROOT)
            (t_b, n_b), (t_a, n_a) = timed(name, a + args.steps, args.core, where), timed(name, a, args.core, where)
            rate = (n_b - n_a) / (t_b - t_a)
            rounds[name].append(rate)
            print(f"round {r + 1}/{args.rounds}: {name}: {rate:.1f} env steps/s", flush=True)
    best = {name: max(rates) for name, rates in rounds.items()}
    updates = json.loads(subprocess.run([*pinned(args.core), sys.executable, __file__, "--updates", str(args.repeats)],
                                        env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True, capture_output=True,
                                        text=True, cwd=ROOT).stdout.strip().splitlines()[-1])
    meta = {**numerics(), "rounds": args.rounds, "steps": args.steps}
    text = table(best, updates, meta, args.before)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    if args.results:
        write_results(args.results, {"env_steps_per_s": best, "rounds": rounds, "update_ms": updates,
                                     "skipped": [n for n in wanted if n not in names]},
                      provenance(vars(args), 0, time.perf_counter() - start,
                                 ["python", "benchmarks/bench_throughput.py", *sys.argv[1:]], git=git))


if __name__ == "__main__":
    main()
