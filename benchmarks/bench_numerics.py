"""What the numerics mode costs (Chapter 0, "Numerics"): each mode in its own process, measured in one run.

    python benchmarks/bench_numerics.py [--rounds 3] [--repeats 100] [--results results/bench/numerics.json]

MKL reads its branch once per process, so every mode runs in a fresh subprocess, and the modes alternate
round by round so that drift on a shared machine falls on all of them alike. Each process times, on one
thread: a SAC update of the experts' size (256×256, batch 256, Mo-HalfCheetah's shapes), a MOIQ update of the
learners' size (128×128, 256 policy + 256 expert rows, three preferences) and one batch-1 action of a 256×256
actor (what a rollout costs per step). Ratios against ``native`` (MKL's own dispatch) are what to read; the
medians over rounds are reported. ``--markdown FILE`` writes the table Chapter 0 includes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

MODES = {"native": {"MOIRL_NUMERICS": "native"}, "portable": {"MOIRL_NUMERICS": "portable"},
         "COMPATIBLE": {"MOIRL_NUMERICS": "portable", "MKL_CBWR": "COMPATIBLE"}}
PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]


def random_batch(rows: int, obs_dim: int, act_dim: int, seed: int, n_prefs: int = 3):
    """A :class:`~moirl_lite.agents.Batch` of random rows with two objectives (shared with bench_throughput)."""
    import torch

    from moirl_lite.agents import Batch

    g = torch.Generator().manual_seed(seed)
    return Batch(torch.randn(rows, obs_dim, generator=g), torch.rand(rows, act_dim, generator=g) * 2 - 1,
                 torch.randn(rows, 2, generator=g), torch.randn(rows, obs_dim, generator=g),
                 (torch.rand(rows, generator=g) < 0.05).float(), torch.randint(n_prefs, (rows,), generator=g))


def ms_per_call(fn, n: int, warmup: int = 5) -> float:
    """Milliseconds per call of ``fn`` over ``n`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e3 * (time.perf_counter() - start) / n


def measure(repeats: int) -> dict:
    """Run inside one subprocess: milliseconds per SAC update, per MOIQ update and per batch-1 action."""
    import torch

    import moirl_lite  # noqa: F401  (applies the mode before torch's first matrix product)
    from moirl_lite.agents import MOIQ, SAC
    from moirl_lite.provenance import numerics

    torch.set_num_threads(1)
    torch.manual_seed(0)

    sac = SAC(17, 6, PREFS[:1], hidden=(256, 256))
    moiq = MOIQ(17, 6, PREFS, beta=5.0, hidden=(128, 128), absorbing=True)
    sac_batch = random_batch(256, 17, 6, 1, n_prefs=1)
    expert, policy = random_batch(256, 17, 6, 2), random_batch(256, 17, 6, 3)
    obs, w = torch.randn(1, 17), torch.tensor([PREFS[0]])

    def act():
        with torch.no_grad():
            sac.actor.mode(obs, w)

    return {"sac_update_ms": ms_per_call(lambda: sac.update(sac_batch), repeats),
            "moiq_update_ms": ms_per_call(lambda: moiq.update(expert, policy), repeats),
            "action_ms": ms_per_call(act, 20 * repeats), "numerics": numerics()}


def in_subprocess(mode: str, repeats: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "MOIRL_NUMERICS")}
    env.update(MODES[mode])
    out = subprocess.run([sys.executable, __file__, "--child", str(repeats)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def table(summary: dict) -> str:
    rows = ["| mode | MKL branch | SAC update (256×256) | MOIQ update (128×128) | one action (batch 1) |",
            "|---|---|---|---|---|"]
    base = summary["native"]
    for mode, m in summary.items():
        cells = [f"{m[k]:.2f} ms ({m[k] / base[k]:.2f}×)" if k != "action_ms" else
                 f"{1e3 * m[k]:.0f} µs ({m[k] / base[k]:.2f}×)" for k in ("sac_update_ms", "moiq_update_ms", "action_ms")]
        rows.append(f"| `{mode}` | {m['numerics']['mkl_branch']} | " + " | ".join(cells) + " |")
    cpu = base["numerics"]
    return "\n".join(rows) + (f"\n\nMeasured on {cpu['cpu_model']} (torch's vector ISA {cpu['torch_cpu_capability']}), "
                              "one thread; the median of the rounds, ratios against `native`.\n")


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        print(json.dumps(measure(int(sys.argv[2]))))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=100)
    ap.add_argument("--results", help="also write the measurements to this JSON file (with provenance)")
    ap.add_argument("--markdown", help="also write the table as Markdown (Chapter 0 includes results/bench/numerics.md)")
    args = ap.parse_args()
    from moirl_lite.provenance import git_commit, provenance, write_results

    start, git = time.perf_counter(), git_commit()  # before this run writes its own files
    runs = {mode: [] for mode in MODES}
    for r in range(args.rounds):
        for mode in MODES:
            runs[mode].append(in_subprocess(mode, args.repeats))
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{m} SAC {runs[m][-1]['sac_update_ms']:.2f} ms" for m in MODES))
    keys = ("sac_update_ms", "moiq_update_ms", "action_ms")
    median = lambda xs: sorted(xs)[len(xs) // 2]
    summary = {mode: {**{k: median([x[k] for x in xs]) for k in keys}, "numerics": xs[0]["numerics"]}
               for mode, xs in runs.items()}
    print(table(summary))
    if args.markdown:
        from pathlib import Path

        Path(args.markdown).write_text(table(summary))
    if args.results:
        write_results(args.results, {"summary": summary, "rounds": runs},
                      provenance(vars(args), None, time.perf_counter() - start,
                                 ["python", "benchmarks/bench_numerics.py", *sys.argv[1:]], git=git))


if __name__ == "__main__":
    main()
