"""Is a shipped network still what its files say? Exact replays where the arithmetic is the same,
statistical ones where it is not (Chapter 6, "Replays on another machine"; Chapter 0, "Numerics").

A MuJoCo episode is chaotic: a difference in the 7th digit of one action, which is all that separates two
processors' matrix products, becomes a fall a few hundred steps later. A replay record
(``python -m moirl_lite replay``) therefore keeps, for one saved actor, the digest of its weights, the digest
of its actions on fixed inputs, and the vector return and length of every episode it played from known reset
seeds. :func:`check_replay` plays the same episodes again:

- the weights must be the recorded ones: a file swapped for another seed's fails here, on any machine;
- **exact**: where this process computes the recorded action digest, it computes every action of the network
  bit for bit as the recording machine did, and MuJoCo has no processor-dependent code path, so the first
  episodes must give the recorded returns and lengths to the last digit;
- **statistical**: elsewhere (another ISA, another MKL, ``MOIRL_NUMERICS=native``), each preference's mean
  ωᵀ-return over all recorded episodes must lie within ``z`` standard errors of the recorded mean (Welch's
  standard error of a difference of two means: episodes are independent draws of the chaos).
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np
import torch

from .evaluate import actor_policy, evaluate

#: Standard errors a statistical replay may differ by. Measured on the 36 (network, preference) pairs of the
#: shipped MuJoCo networks, MKL's default dispatch against its AVX2 branch on one AMD machine: |z| ≤ 3.0.
Z_TOLERANCE = 5.0


def weights_digest(actor) -> str:
    """SHA-256 (first 16 hex digits) of an actor's tensors, names included: which network this is."""
    h = hashlib.sha256()
    for name, tensor in sorted(actor.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().to(torch.float32).contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def action_digest(actor, preferences, n: int = 32, seed: int = 0) -> str:
    """SHA-256 (16 hex digits) of the actor's mean actions on ``n`` fixed inputs per preference, one input at
    a time as in a rollout: equal digests mean this process computes the network bit for bit as another did."""
    rng = np.random.default_rng(seed)
    center, half = actor.scale.center.numpy(), actor.scale.halfwidth.numpy()
    obs = (center + half * rng.standard_normal((n, center.size))).astype(np.float32)
    policy, h = actor_policy(actor), hashlib.sha256()
    for w in np.asarray(preferences, dtype=np.float32):
        for o in obs:
            h.update(np.asarray(policy(o, w), dtype=np.float32).tobytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def probe_digest() -> str:
    """:func:`action_digest` of one fixed 256×256 actor: a fingerprint of how this process rounds, recorded in
    every results file's provenance (``numerics``)."""
    from .nets import Actor

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        actor = Actor(17, 6, 2, (256, 256)).eval()
    return action_digest(actor, [[0.9, 0.1], [0.1, 0.9]], n=8)


def replay_episodes(actor, env_id: str, preferences, episodes: int, seed: int) -> dict:
    """Mean-action episodes of ``actor`` under each ω, episode i from reset seed ``seed + i`` (as
    :func:`~moirl_lite.evaluate.evaluate`): per-episode vector returns ``(P, E, d)`` and lengths ``(P, E)``."""
    rolls = evaluate(actor_policy(actor), env_id, preferences, episodes, seed=seed)
    return {"env_id": env_id, "preferences": np.asarray(preferences, dtype=float).tolist(), "seed": int(seed),
            "episodes": int(episodes), "vector_returns": [r.vector_returns.tolist() for r in rolls],
            "lengths": [r.lengths.tolist() for r in rolls]}


def record_replay(actor, env_id: str, preferences, episodes: int, seed: int) -> dict:
    """What ``python -m moirl_lite replay`` stores: the two digests and :func:`replay_episodes`."""
    return {"weights": weights_digest(actor), "actions": action_digest(actor, preferences),
            **replay_episodes(actor, env_id, preferences, episodes, seed)}


def mean_scalar_returns(episodes: dict) -> list[float]:
    """Mean ωᵀR per preference of :func:`replay_episodes`' output (or a replay record)."""
    return _scalar(episodes).mean(1).tolist()


def _scalar(episodes: dict) -> np.ndarray:
    """ωᵀR per preference and episode, ``(P, E)``."""
    R, W = np.asarray(episodes["vector_returns"], dtype=float), np.asarray(episodes["preferences"], dtype=float)
    return np.einsum("ped,pd->pe", R, W)


def compare_statistically(now: dict, recorded: dict, z: float = Z_TOLERANCE) -> list[dict]:
    """Per preference: the mean ωᵀ-return now and recorded, Welch's z of their difference, and whether |z| ≤ ``z``."""
    rows = []
    for w, x, y in zip(recorded["preferences"], _scalar(now), _scalar(recorded)):
        se = np.sqrt(x.var(ddof=1) / len(x) + y.var(ddof=1) / len(y)) if min(len(x), len(y)) > 1 else 0.0
        rows.append(_z_row(w, x.mean(), y, se, z))
    return rows


def _z_row(w, now: float, recorded: np.ndarray, se: float, z: float) -> dict:
    """One preference's comparison; a floor of 1e-6 of the return keeps identical deterministic episodes
    comparable."""
    se = max(se, 1e-6 * (1 + abs(recorded.mean())))
    score = float((now - recorded.mean()) / se)
    return {"preference": w, "now": float(now), "recorded": float(recorded.mean()), "z": score, "ok": abs(score) <= z}


def compare_to_means(means, recorded: dict, z: float = Z_TOLERANCE) -> list[dict]:
    """:func:`compare_statistically` for a run that kept only its mean vector return per preference (a results
    file's ``test``): the recorded episodes' spread stands for both sides."""
    x = np.einsum("pd,pd->p", np.asarray(means, dtype=float), np.asarray(recorded["preferences"], dtype=float))
    return [_z_row(w, m, y, np.sqrt(2 * y.var(ddof=1) / len(y)), z)
            for w, m, y in zip(recorded["preferences"], x, _scalar(recorded))]


def check_replay(actor, record: dict, exact: bool | None = None, exact_episodes: int = 2) -> dict:
    """Replay ``actor`` against a replay ``record`` (see the module docstring). ``exact=None`` takes the exact
    path where this process reproduces the record's action digest, the statistical one otherwise; ``True`` or
    ``False`` forces one. Returns ``{"path", "problems", "rows", "ok"}``; ``problems`` says what failed, in words."""
    problems, weights = [], weights_digest(actor)
    if weights != record["weights"]:
        problems.append(f"the weights are not the recorded network's (digest {weights}, recorded {record['weights']})")
    prefs = record["preferences"]
    same_arithmetic = action_digest(actor, prefs) == record["actions"]
    path = ("exact" if same_arithmetic else "statistical") if exact is None else ("exact" if exact else "statistical")
    if path == "exact":
        k = min(exact_episodes, record["episodes"])
        now = replay_episodes(actor, record["env_id"], prefs, k, record["seed"])
        rows = []
        for j, w in enumerate(prefs):
            R_now, R_rec = np.asarray(now["vector_returns"][j]), np.asarray(record["vector_returns"][j][:k])
            ok = np.array_equal(now["lengths"][j], record["lengths"][j][:k]) and np.allclose(R_now, R_rec, rtol=1e-9,
                                                                                            atol=1e-9)
            rows.append({"preference": w, "now": R_now.tolist(), "recorded": R_rec.tolist(), "ok": bool(ok)})
            if not ok:
                problems.append(f"ω = {w}: the first {k} episodes return {np.round(R_now, 3).tolist()}, recorded "
                                f"{np.round(R_rec, 3).tolist()}, although this machine computes the recorded actions")
    else:
        now = replay_episodes(actor, record["env_id"], prefs, record["episodes"], record["seed"])
        rows = compare_statistically(now, record)
        problems += [f"ω = {r['preference']}: mean ωᵀR {r['now']:.1f} against the recorded {r['recorded']:.1f} "
                     f"(z = {r['z']:.1f}, more than {Z_TOLERANCE:g} standard errors)" for r in rows if not r["ok"]]
    return {"path": path, "same_arithmetic": same_arithmetic, "problems": problems, "rows": rows, "ok": not problems}


def demonstrations_against_replays(demos, records: list[dict], horizon: int = 1000) -> list[dict]:
    """How stable each expert is (Chapter 6, ``data/README.md``): its demonstrations, made on the machine that
    trained it, beside its replay ``records`` (one per expert, the same reset seeds, made elsewhere or in
    another numerics mode). Per expert: mean and spread of ωᵀR on both sides, the episodes that ended before
    ``horizon`` steps (falls), and Welch's z of the difference (:func:`compare_statistically`)."""
    R = demos.vector_returns()
    rows = []
    for record in records:
        (w,) = record["preferences"]
        mine = np.all(np.isclose(demos.preference, w), axis=1)
        demo = {"preferences": [w], "vector_returns": [R[mine]]}
        (row,) = compare_statistically({"preferences": [w], "vector_returns": record["vector_returns"]}, demo)
        a, b = _scalar(demo)[0], _scalar(record)[0]
        rows.append({"preference": w, "demos_mean": float(a.mean()), "demos_std": float(a.std(ddof=1)),
                     "demos_falls": int((demos.lengths[mine] < horizon).sum()), "replay_mean": float(b.mean()),
                     "replay_std": float(b.std(ddof=1)), "replay_falls": int((np.asarray(record["lengths"][0]) < horizon).sum()),
                     "episodes": int(mine.sum()), "z": row["z"]})
    return rows
