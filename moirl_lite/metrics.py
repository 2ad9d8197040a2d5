"""Multi-objective metrics: Pareto filtering, convex coverage set, hypervolume, EUM, normalized return.

Every objective is maximized. Taught in Chapter 1 ("Multi-objective MDPs"); the paper reports
hypervolume and EUM in Tables 3 and 6 and normalized return in Tables 2 and 5.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from .preferences import validate_preferences


def _as_points(points) -> np.ndarray:
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[None, :]
    if P.ndim != 2:
        raise ValueError(f"Points must be shaped (n, d), got {P.shape}.")
    if not np.all(np.isfinite(P)):
        raise ValueError("Points must be finite.")
    return P


def dominates(p, q) -> bool:
    """True when p Pareto-dominates q: p ≥ q in every objective and p > q in one."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return bool(np.all(p >= q) and np.any(p > q))


def pareto_filter(points) -> np.ndarray:
    """The non-dominated rows of ``points`` (duplicates kept once), in their original order."""
    P = _as_points(points)
    keep = []
    for i, p in enumerate(P):
        dominated = np.any(np.all(P >= p, axis=1) & np.any(P > p, axis=1))
        duplicate = any(np.array_equal(p, P[j]) for j in keep)
        if not dominated and not duplicate:
            keep.append(i)
    return P[keep]


def convex_coverage_set(points, tol: float = 1e-9) -> np.ndarray:
    """The points that maximize ωᵀp for at least one ω on the simplex (ties included).

    For each non-dominated p, a linear program maximizes the margin x subject to
    ωᵀ(p − q) ≥ x for every other q and ω ∈ simplex; p belongs to the set when x ≥ −tol.
    """
    P = pareto_filter(points)
    n, d = P.shape
    keep = []
    for i in range(n):
        others = np.delete(P, i, axis=0)
        if len(others) == 0:
            keep.append(i)
            continue
        # variables (ω_1..ω_d, x); maximize x  <=>  minimize -x
        c = np.zeros(d + 1)
        c[-1] = -1.0
        A_ub = np.hstack([-(P[i] - others), np.ones((len(others), 1))])
        b_ub = np.zeros(len(others))
        A_eq = np.hstack([np.ones((1, d)), np.zeros((1, 1))])
        bounds = [(0.0, 1.0)] * d + [(None, None)]
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs")
        if res.status == 0 and -res.fun >= -tol:
            keep.append(i)
    return P[keep]


def hypervolume(points, ref) -> float:
    """Exact hypervolume dominated by ``points`` and bounded below by the reference point ``ref``.

    Points that do not strictly dominate ``ref`` in every objective add nothing. Exact for any d
    by slicing along the last objective (d = 2 is a single sweep); fast for the 2 and 3 objectives
    of the paper's tables.
    """
    P = _as_points(points)
    ref = np.asarray(ref, dtype=float)
    if ref.shape != (P.shape[1],):
        raise ValueError(f"Reference point has {ref.size} entries but points have {P.shape[1]} objectives.")
    P = P[np.all(P > ref, axis=1)]
    if len(P) == 0:
        return 0.0
    return float(_hv(pareto_filter(P), ref))


def _hv(P: np.ndarray, ref: np.ndarray) -> float:
    d = P.shape[1]
    if d == 1:
        return float(P[:, 0].max() - ref[0])
    if d == 2:
        order = np.argsort(-P[:, 0])
        volume, best_y = 0.0, ref[1]
        for x, y in P[order]:
            if y > best_y:
                volume += (x - ref[0]) * (y - best_y)
                best_y = y
        return volume
    order = np.argsort(-P[:, -1])
    P = P[order]
    volume = 0.0
    for k in range(len(P)):
        lower = P[k + 1, -1] if k + 1 < len(P) else ref[-1]
        height = P[k, -1] - lower
        if height > 0:
            volume += height * _hv(pareto_filter(P[: k + 1, :-1]), ref[:-1])
    return volume


def expected_utility(points, weights) -> float:
    """EUM: the mean over ω in ``weights`` of max_p ωᵀp (Zintgraf et al. 2015; the paper's Tables 3/6)."""
    P = _as_points(points)
    W = validate_preferences(weights, P.shape[1])
    return float(np.mean(np.max(W @ P.T, axis=1)))


def normalized_return(score, random_score, expert_score):
    """(score − random) / (expert − random): 0 for a random policy, 1 for the expert (Agarwal et al. 2021).

    Works elementwise on arrays; raises ``ValueError`` where expert and random scores coincide.
    """
    score, random_score, expert_score = (np.asarray(x, dtype=float) for x in (score, random_score, expert_score))
    gap = expert_score - random_score
    if np.any(np.isclose(gap, 0.0)):
        raise ValueError("Expert and random scores coincide; the normalized return is undefined.")
    out = (score - random_score) / gap
    return float(out) if out.ndim == 0 else out


def optimality_interval(points, i: int, tol: float = 1e-12) -> tuple[float, float] | None:
    """For two objectives: the interval [lo, hi] of ω₁ (ω = [ω₁, 1 − ω₁]) on which point ``i``
    maximizes ωᵀp among ``points`` (ties count), or ``None`` if it is never optimal.

    Each rival q gives one linear condition ω₁(Δ₁ − Δ₂) + Δ₂ ≥ 0 with Δ = p_i − q; intersecting them
    with [0, 1] gives the interval. This is the computation behind the paper's ambiguity remark
    (§3: the farthest DST treasure is optimal from about [0.607, 0.393] to [1, 0]). Chapter 1.
    """
    P = _as_points(points)
    if P.shape[1] != 2:
        raise ValueError("optimality_interval() is for two objectives.")
    lo, hi = 0.0, 1.0
    for j, q in enumerate(P):
        if j == i:
            continue
        d1, d2 = P[i] - q
        slope, offset = d1 - d2, d2  # condition: slope * w + offset >= 0
        if abs(slope) <= tol:
            if offset < -tol:
                return None
        elif slope > 0:
            lo = max(lo, -offset / slope)
        else:
            hi = min(hi, -offset / slope)
    return (float(lo), float(hi)) if lo <= hi + tol else None


def confusion_matrix(true, predicted, n_classes: int | None = None) -> np.ndarray:
    """Counts C[i, j] of items with true class i predicted as j (both integer labels from 0)."""
    true, predicted = np.asarray(true, dtype=int), np.asarray(predicted, dtype=int)
    if true.shape != predicted.shape:
        raise ValueError(f"true {true.shape} and predicted {predicted.shape} labels differ in shape.")
    k = n_classes if n_classes is not None else int(max(true.max(), predicted.max())) + 1
    C = np.zeros((k, k), dtype=int)
    np.add.at(C, (true, predicted), 1)
    return C


def nmi(true, predicted) -> float:
    """Normalized mutual information between true preferences and predicted classes (paper Table 1).

    scikit-learn's ``normalized_mutual_info_score`` (arithmetic normalization): 1 when the
    classifier separates the preferences perfectly (up to relabelling), 0 when it ignores them.
    Taught in Chapter 5.
    """
    from sklearn.metrics import normalized_mutual_info_score

    return float(normalized_mutual_info_score(np.asarray(true), np.asarray(predicted)))


def _row_entropy(counts: np.ndarray) -> np.ndarray:
    p = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.sum(np.where(p > 0, p * np.log(p), 0.0), axis=1)


def average_entropy(true, predicted, n_classes: int | None = None) -> float:
    """ENT (paper Table 1): the mean of two average conditional entropies, in nats.

    "Classification consistency under fixed preferences": the entropy of the predicted class among
    trajectories of one preference, averaged over preferences; and "latent preference consistency
    under fixed classifications": the entropy of the true preference among trajectories given one
    class, averaged over the classes that occur. 0 for a perfect classifier; ln n for one that
    assigns classes at random. Taught in Chapter 5.
    """
    C = confusion_matrix(true, predicted, n_classes)
    given_pref = _row_entropy(C[C.sum(1) > 0])
    given_class = _row_entropy(C.T[C.sum(0) > 0])
    return float((given_pref.mean() + given_class.mean()) / 2)


def iqm(scores) -> float:
    """Interquartile mean: the mean of the middle 50 % of all scores (runs × tasks flattened), the
    aggregate of the paper's Appendix A.3 (Agarwal et al. 2021, rliable's ``aggregate_iqm``). Chapter 6."""
    x = np.sort(np.asarray(scores, dtype=float).ravel())
    if x.size == 0:
        raise ValueError("iqm() of no scores.")
    cut = int(np.floor(0.25 * x.size))  # scipy's trim_mean(x, 0.25): drop this many from each end
    return float(x[cut: x.size - cut].mean())


def iqm_interval(scores, reps: int = 2000, confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """A stratified-bootstrap confidence interval of :func:`iqm` over runs (rows of ``scores``, shaped
    runs × tasks), with rliable's ``get_interval_estimates``. Needs at least two runs: one run has no
    spread to resample, and its interval would have zero width. Chapter 6."""
    from rliable import library
    from rliable import metrics as rly_metrics

    scores = np.atleast_2d(np.asarray(scores, dtype=float))
    if scores.shape[0] < 2:  # every resample of one run is that run: a zero-width interval that means nothing
        raise ValueError(f"A bootstrap over runs needs at least 2 runs (rows); got {scores.shape[0]}.")
    np.random.seed(seed)  # rliable draws from NumPy's global generator
    _, ci = library.get_interval_estimates({"x": scores}, lambda s: np.array([rly_metrics.aggregate_iqm(s)]),
                                           reps=reps, confidence_interval_size=confidence)
    lo, hi = ci["x"][:, 0]
    return float(lo), float(hi)


def kept_success_rate(success, episodes: int) -> float:
    """The expected success rate of the network that a k-episode evaluation keeps (Chapter 6, "Which network is
    best"; exercise 6.3).

    Network i finishes each of its ``episodes`` episodes with probability ``success[i]``, independently, and the
    network with the most finished episodes is kept, the first among equals (Table 5's best model is the first
    best evaluation). With X_j ~ Binomial(k, q_j),
    P(i kept) = Σ_s P(X_i = s) · Π_{j<i} P(X_j < s) · Π_{j>i} P(X_j ≤ s), and the result is Σ_i P(i kept)·q_i.
    """
    from scipy.stats import binom

    q = np.asarray(success, dtype=float)
    if q.ndim != 1 or q.size == 0 or np.any((q < 0) | (q > 1)):
        raise ValueError(f"success must be a non-empty list of probabilities in [0, 1], got {success!r}.")
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}.")
    s = np.arange(int(episodes) + 1)
    pmf = binom.pmf(s[None], episodes, q[:, None])  # (networks, k + 1)
    below = binom.cdf(s[None] - 1, episodes, q[:, None])  # P(X_j < s)
    at_most = binom.cdf(s[None], episodes, q[:, None])  # P(X_j ≤ s)
    kept = np.array([(pmf[i] * np.prod(below[:i], 0) * np.prod(at_most[i + 1:], 0)).sum() for i in range(q.size)])
    return float(kept @ q)
