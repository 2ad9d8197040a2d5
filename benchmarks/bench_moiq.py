"""MOIQ's cost, measured in one run: IQ vs SAC updates, MOIQ over 3 preferences vs one IQ update, env steps/s.

    python benchmarks/bench_moiq.py [--hidden 256] [--repeats 200] [--results results/bench/moiq.json]

All updates see the same batch: 256 policy rows and 256 expert rows of continuous DST-shaped data
(the rows of all preferences mixed, as in training). SAC is given the 512 rows as its batch.
"Naive" is what MOIQ would cost without batching preferences: three separate IQ updates.
"MOIQ + absorbing" is the configuration the book trains (DAC's absorbing state, ``absorbing=True``).
Ratios are what to read; absolute times depend on the machine.
"""

from __future__ import annotations

import argparse
import time

import torch

from moirl_lite.agents import MOIQ, SAC, Batch
from moirl_lite.demos import collect_demonstrations, concatenate
from moirl_lite.envs.continuous_dst import ENV_ID
from moirl_lite.train import TrainConfig, train

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
LOW, HIGH = [0.0, 0.0], [11.0, 11.0]


def batch(rows: int, n_prefs: int, seed: int) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(torch.rand(rows, 2, generator=g) * 11, torch.rand(rows, 2, generator=g) * 2 - 1,
                 torch.randn(rows, 2, generator=g), torch.rand(rows, 2, generator=g) * 11,
                 (torch.rand(rows, generator=g) < 0.05).float(), torch.randint(n_prefs, (rows,), generator=g))


def per_update(fn, repeats: int) -> float:
    for _ in range(10):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def env_steps_per_second(algo: str, hidden, steps: int, demos) -> float:
    cfg = TrainConfig(algo=algo, preferences=PREFS if algo != "sac" else PREFS[:1], steps=steps, warmup=200,
                      hidden=hidden, eval_every=10**9, checkpoint_every=10**9, random_start=algo == "sac",
                      absorbing=algo != "sac")
    start = time.perf_counter()
    train(cfg, demos if algo != "sac" else None, progress=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hidden", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--steps", type=int, default=2000, help="env steps for the end-to-end rate")
    ap.add_argument("--results", help="also write the measurements to this JSON file (with provenance)")
    args = ap.parse_args()
    start = time.perf_counter()
    torch.set_num_threads(1)
    hidden = (args.hidden, args.hidden)
    torch.manual_seed(0)
    sac = SAC(2, 2, PREFS, hidden=hidden, obs_low=LOW, obs_high=HIGH)
    iq = MOIQ(2, 2, PREFS[:1], beta=0.0, hidden=hidden, obs_low=LOW, obs_high=HIGH)
    moiq = MOIQ(2, 2, PREFS, beta=5.0, hidden=hidden, obs_low=LOW, obs_high=HIGH)
    moiq_abs = MOIQ(2, 2, PREFS, beta=5.0, hidden=hidden, obs_low=LOW, obs_high=HIGH, absorbing=True)
    exp1, pol1 = batch(256, 1, 1), batch(256, 1, 2)
    exp3, pol3 = batch(256, 3, 1), batch(256, 3, 2)
    t_sac = per_update(lambda: sac.update(Batch.cat(exp3, pol3)), args.repeats)
    t_iq = per_update(lambda: iq.update(exp1, pol1), args.repeats)
    t_moiq = per_update(lambda: moiq.update(exp3, pol3), args.repeats)
    t_abs = per_update(lambda: moiq_abs.update(exp3, pol3), args.repeats)
    print(f"hidden {hidden}, batch 256 policy + 256 expert rows, one thread")
    print(f"  SAC update          {1e3 * t_sac:7.2f} ms   {1 / t_sac:6.0f} updates/s")
    print(f"  IQ update (1 pref)  {1e3 * t_iq:7.2f} ms   {1 / t_iq:6.0f} updates/s   IQ/SAC speed {t_sac / t_iq:.2f}x")
    print(f"  MOIQ update (3)     {1e3 * t_moiq:7.2f} ms   {1 / t_moiq:6.0f} updates/s   "
          f"MOIQ / IQ cost {t_moiq / t_iq:.2f}x (target <= 1.6x; 3 separate IQ updates: 3.00x)")
    print(f"  MOIQ + absorbing    {1e3 * t_abs:7.2f} ms   {1 / t_abs:6.0f} updates/s   MOIQ / IQ cost {t_abs / t_iq:.2f}x")

    def scripted(obs, pref):
        return [0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999]

    demos = concatenate(*[collect_demonstrations(scripted, ENV_ID, w, 2, i) for i, w in enumerate(PREFS)])
    rate = {algo: env_steps_per_second(algo, hidden, args.steps, demos) for algo in ("sac", "moiq")}
    print(f"  end to end (one update per env step): SAC {rate['sac']:.0f} env steps/s, "
          f"MOIQ + absorbing {rate['moiq']:.0f} env steps/s (ratio {rate['moiq'] / rate['sac']:.2f})")
    if args.results:
        import sys

        from moirl_lite.provenance import provenance, write_results

        out = {"hidden": list(hidden), "sac_ms": 1e3 * t_sac, "iq_ms": 1e3 * t_iq, "moiq_ms": 1e3 * t_moiq,
               "moiq_absorbing_ms": 1e3 * t_abs, "iq_over_sac_speed": t_sac / t_iq, "moiq_over_iq_cost": t_moiq / t_iq,
               "moiq_absorbing_over_iq_cost": t_abs / t_iq,
               "env_steps_per_s": rate}
        write_results(args.results, out, provenance(vars(args), None, time.perf_counter() - start,
                                                    ["python", "benchmarks/bench_moiq.py", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
