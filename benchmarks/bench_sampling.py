"""The cost of drawing a preference-balanced batch, against the MOIQ update it feeds, measured in one run.

    python benchmarks/bench_sampling.py [--sizes 10000 100000] [--repeats 200]

Every MOIQ step draws 256 policy rows, balanced over the preferences, from the replay buffer. Finding each
preference's rows by scanning the buffer (``torch.nonzero(pref == j)``) grows with the buffer; the buffer's
kept row lists (``ReplayBuffer.preference_rows``) do not. The baseline is one MOIQ update at Chapter 6's size
(Mo-HalfCheetah: 17-dim states, 6-dim actions, 3 preferences, 128x128, 256 + 256 rows, absorbing state).
Both draws give the same rows (tests/test_agents.py). Ratios are what to read.
"""

from __future__ import annotations

import argparse

import torch
from bench_moiq import per_update as per_call  # the same warm-up-then-time loop; scripts run from benchmarks/

from moirl_lite.agents import MOIQ, ReplayBuffer
from moirl_lite.agents.buffer import preference_rows
from moirl_lite.train import sample_balanced

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
OBS, ACT = 17, 6


def filled(size: int) -> ReplayBuffer:
    """A buffer holding ``size`` rows of 1000-step episodes that cycle through the preferences (a full run's)."""
    buf = ReplayBuffer(size + 1, OBS, ACT, 2)
    g = torch.Generator().manual_seed(0)
    data = {"obs": torch.randn(size, OBS, generator=g), "act": torch.rand(size, ACT, generator=g),
            "reward": torch.randn(size, 2, generator=g), "next_obs": torch.randn(size, OBS, generator=g),
            "done": torch.zeros(size), "pref": (torch.arange(size) // 1000) % 3}
    buf.load_state_dict({"data": data, "size": size, "pos": size})
    return buf


def draw_times(buf: ReplayBuffer, g: torch.Generator, repeats: int) -> tuple[float, float]:
    """Seconds per balanced draw of 256 rows: scanning for each preference's rows, and using the kept lists."""
    scan = per_call(lambda: sample_balanced(buf.contents(), 256, 3, g, preference_rows(buf.contents().pref, 3)), repeats)
    kept = per_call(lambda: sample_balanced(buf.contents(), 256, 3, g, buf.preference_rows(3)), repeats)
    return scan, kept


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    agent = MOIQ(OBS, ACT, PREFS, hidden=(128, 128), absorbing=True)
    g = torch.Generator().manual_seed(0)
    expert, policy = sample_balanced(filled(30_000).contents(), 256, 3, g), sample_balanced(filled(30_000).contents(), 256, 3, g)
    t_update = per_call(lambda: agent.update(expert, policy), args.repeats)
    print(f"one MOIQ update (baseline): {1e3 * t_update:.2f} ms")
    for size in args.sizes:
        t_scan, t_kept = draw_times(filled(size), g, args.repeats)
        print(f"  buffer {size:>7} rows: scan {1e3 * t_scan:6.2f} ms = {t_scan / t_update:.2f} of an update;  "
              f"kept rows {1e3 * t_kept:6.2f} ms = {t_kept / t_update:.3f} of an update  ({t_scan / t_kept:.0f}x)")


if __name__ == "__main__":
    main()
