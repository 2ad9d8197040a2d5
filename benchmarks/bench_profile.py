"""Where an update's time goes (Chapter 0, "What training costs"): SAC's and MOIQ's updates split into phases,
each beside the time its arithmetic alone would take.

    taskset -c 0 python benchmarks/bench_profile.py [--repeats 200] [--results results/bench/profile.json]

The updates are the library's own (``SAC.update``, ``MOIQ.update``) on Mo-HalfCheetah's shapes, as
``bench_throughput.update_times`` builds them. Nothing is copied: the phases are timed by wrapping, for the
duration of the run, the calls an update makes: the actor's sampling (``Actor.sample``), critic forwards
(``VectorCritic.forward``), ``Tensor.backward`` and the optimizers' ``step``; "the rest" is the update's time
minus theirs (targets, losses, indexing, concatenation). One update under ``torch.utils.flop_counter`` gives
each phase's floating-point operations, and a 256-row by 256×256 matrix product timed in the same process gives
the rate at which this core multiplies; FLOPs at that rate is what the phase would cost with no overhead at all.
One thread; pin the process to a quiet core, since the wrapped calls are timed by the clock.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("actor sampling", "critic forward", "backward", "optimizer steps")


@contextlib.contextmanager
def phase_timer(clock: dict, flops=None):
    """Wrap the calls an update makes so that each adds its seconds (and, with a FlopCounterMode, its FLOPs)
    to ``clock[phase]``; restores the originals on exit."""
    import torch

    from moirl_lite.nets import Actor, VectorCritic
    from moirl_lite.optim import Adam

    targets = {"actor sampling": (Actor, "sample"), "critic forward": (VectorCritic, "forward"),
               "backward": (torch.Tensor, "backward"), "optimizer steps": (Adam, "step")}
    originals = {name: getattr(owner, attr) for name, (owner, attr) in targets.items()}

    def timed(name, fn):
        def wrapper(*args, **kwargs):
            f0, t0 = flops.get_total_flops() if flops else 0, time.perf_counter()
            out = fn(*args, **kwargs)
            seconds, entry = time.perf_counter() - t0, clock.setdefault(name, [0.0, 0])
            entry[0] += seconds
            entry[1] += (flops.get_total_flops() - f0) if flops else 0
            return out
        return wrapper

    for name, (owner, attr) in targets.items():
        setattr(owner, attr, timed(name, originals[name]))
    try:
        yield clock
    finally:
        for name, (owner, attr) in targets.items():
            setattr(owner, attr, originals[name])


def gemm_gflops(repeats: int = 200) -> float:
    """This core's rate on the updates' largest product: 256 rows by a 256×256 weight, float32, one thread."""
    import torch

    x, w = torch.randn(256, 256), torch.randn(256, 256)
    for _ in range(20):
        x @ w
    start = time.perf_counter()
    for _ in range(repeats):
        x @ w
    return 2 * 256**3 * repeats / (time.perf_counter() - start) / 1e9


def profile(update, repeats: int, rate: float) -> dict:
    """Per-phase milliseconds per update (over ``repeats`` updates) and MFLOP per update for ``update()``."""
    from torch.utils.flop_counter import FlopCounterMode

    for _ in range(10):
        update()
    counted: dict = {}
    with FlopCounterMode(display=False) as flops, phase_timer(counted, flops):
        update()
    total_flops = flops.get_total_flops()
    clock: dict = {}
    with phase_timer(clock):
        start = time.perf_counter()
        for _ in range(repeats):
            update()
        total = time.perf_counter() - start
    rows = {name: {"ms": 1e3 * clock[name][0] / repeats, "mflop": counted[name][1] / 1e6} for name in PHASES}
    rows["the rest"] = {"ms": 1e3 * total / repeats - sum(r["ms"] for r in rows.values()),
                        "mflop": (total_flops - sum(counted[n][1] for n in PHASES)) / 1e6}
    for r in rows.values():
        r["floor_ms"] = r["mflop"] / rate
    return {"phases": rows, "total_ms": 1e3 * total / repeats, "mflop": total_flops / 1e6,
            "floor_ms": total_flops / 1e6 / rate}


def measure(repeats: int) -> dict:
    import torch

    import moirl_lite  # noqa: F401  (numerics mode before the first matrix product)
    from moirl_lite.agents import MOIQ, SAC
    from moirl_lite.config import tune_allocator

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_numerics import random_batch
    from bench_throughput import PREFS

    torch.set_num_threads(1)
    tune_allocator()
    torch.manual_seed(0)
    rate = gemm_gflops()
    sac, sac_batch = SAC(17, 6, PREFS[:1], hidden=(256, 256)), random_batch(256, 17, 6, 1, 1)
    moiq = MOIQ(17, 6, PREFS, beta=5.0, hidden=(128, 128), absorbing=True)
    expert, policy = random_batch(256, 17, 6, 2, 3), random_batch(256, 17, 6, 3, 3)
    return {"gemm_gflops": rate,
            "sac_256": profile(lambda: sac.update(sac_batch), repeats, rate),
            "moiq_128": profile(lambda: moiq.update(expert, policy), repeats, rate)}


def table(out: dict, meta: dict) -> str:
    names = {"sac_256": "SAC 256×256", "moiq_128": "MOIQ 128×128, 3 preferences"}
    rows = ["| update | phase | ms | MFLOP | ms at the product's rate | above that |", "|---|---|---|---|---|---|"]
    for key, label in names.items():
        p = out[key]
        for name, r in p["phases"].items():
            rows.append(f"| {label} | {name} | {r['ms']:.2f} | {r['mflop']:.0f} | {r['floor_ms']:.2f} | "
                        f"{r['ms'] - r['floor_ms']:.2f} |")
        rows.append(f"| {label} | **whole update** | **{p['total_ms']:.2f}** | {p['mflop']:.0f} | "
                    f"{p['floor_ms']:.2f} | {p['total_ms'] - p['floor_ms']:.2f} |")
    return "\n".join(rows) + (f"\n\nOne thread on {meta['cpu_model']} (torch's vector ISA {meta['torch_cpu_capability']});"
                              f" a 256-row by 256×256 product ran at {out['gemm_gflops']:.0f} GFLOP/s in the same"
                              " process, the rate the fourth column assumes.\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=200, help="updates timed per learner")
    ap.add_argument("--results", help="also write the measurements to this JSON file (with provenance)")
    ap.add_argument("--markdown", help="also write the table as Markdown (Chapter 0 includes results/bench/profile.md)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from moirl_lite.provenance import git_commit, numerics, provenance, write_results

    start, git = time.perf_counter(), git_commit()
    out = measure(args.repeats)
    text = table(out, numerics())
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    if args.results:
        write_results(args.results, out, provenance(vars(args), 0, time.perf_counter() - start,
                                                    ["python", "benchmarks/bench_profile.py", *sys.argv[1:]], git=git))


if __name__ == "__main__":
    main()
