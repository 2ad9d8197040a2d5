"""Annotation regimes: which demonstrations carry a preference label, and is it right (paper §5, A.4, Table 4).

Each regime is a transform of a :class:`~moirl_lite.demos.Demonstrations` set that keeps or drops
whole trajectories and sets ``label`` / ``annotated``; the ground truth stays in ``preference``.
Nothing is lost or duplicated (the tests count). Taught in Chapter 5.
"""

from __future__ import annotations

import numpy as np

from .demos import Demonstrations
from .preferences import validate_preference

#: Table 4's misspecified labels for the 2-objective environments, by true preference.
TABLE4_NOISY_2D = {(0.9, 0.1): (0.8, 0.2), (0.5, 0.5): (0.4, 0.6), (0.1, 0.9): (0.2, 0.8)}


def preference_key(w) -> tuple:
    """A preference as a dictionary key (rounded, so 0.1 read from a file equals 0.1 typed)."""
    return tuple(np.round(np.asarray(w, dtype=float), 12))


def _groups(demos: Demonstrations) -> dict[tuple, np.ndarray]:
    """Trajectory indices by true preference, in file order."""
    keys = [preference_key(w) for w in demos.preference]
    out: dict[tuple, list] = {}
    for i, k in enumerate(keys):
        out.setdefault(k, []).append(i)
    return {k: np.array(v) for k, v in out.items()}


def full(demos: Demonstrations) -> Demonstrations:
    """Every trajectory annotated with its true preference (Table 5's "full annotation")."""
    out = demos.select(np.arange(demos.n_episodes))
    out.label = out.preference.copy()
    out.annotated[:] = True
    return out


def subsample(demos: Demonstrations, per_preference: int, labeled: int = 1, seed: int = 0) -> Demonstrations:
    """``per_preference`` trajectories of each preference, of which ``labeled`` keep their true label.

    ``subsample(d, 10, 1)`` is the paper's low-annotation regime and ``subsample(d, 100, 1)`` its 1 %
    regime. Unlabelled trajectories keep ``label`` = their true preference for bookkeeping, with
    ``annotated`` False: a learner must not read it.
    """
    rng = np.random.default_rng(seed)
    keep, annotated = [], []
    for w, idx in _groups(demos).items():
        if len(idx) < per_preference:
            raise ValueError(f"Preference {list(w)} has {len(idx)} trajectories; {per_preference} were asked for.")
        if not 0 <= labeled <= per_preference:
            raise ValueError(f"labeled must be between 0 and {per_preference}, got {labeled}.")
        chosen = idx[:per_preference]
        flags = np.zeros(per_preference, dtype=bool)
        flags[rng.choice(per_preference, size=labeled, replace=False)] = True
        keep.append(chosen)
        annotated.append(flags)
    out = demos.select(np.concatenate(keep))
    out.label = out.preference.copy()
    out.annotated = np.concatenate(annotated)
    return out


def noisy(demos: Demonstrations, mapping: dict | None = None) -> Demonstrations:
    """Replace every *annotated* trajectory's label by a misspecified preference (paper Table 4).

    ``mapping`` maps a true preference (tuple) to the wrong label; the default is Table 4's for
    two objectives: [0.9, 0.1] → [0.8, 0.2], [0.5, 0.5] → [0.4, 0.6], [0.1, 0.9] → [0.2, 0.8].
    """
    mapping = TABLE4_NOISY_2D if mapping is None else mapping
    table = {preference_key(k): validate_preference(v) for k, v in mapping.items()}
    out = demos.select(np.arange(demos.n_episodes))
    for i in np.flatnonzero(out.annotated):
        key = preference_key(out.preference[i])
        if key not in table:
            raise ValueError(f"No misspecified label given for preference {list(key)}.")
        out.label[i] = table[key]
    return out


def imbalanced(demos: Demonstrations, counts, labeled: int = 1, seed: int = 0) -> Demonstrations:
    """Keep ``counts[j]`` trajectories of the j-th preference (in order of first appearance), ``labeled`` each
    annotated (Figure 9's (x, y, z) data sets)."""
    groups = list(_groups(demos).items())
    if len(counts) != len(groups):
        raise ValueError(f"{len(counts)} counts for {len(groups)} preferences.")
    rng = np.random.default_rng(seed)
    keep, annotated = [], []
    for (w, idx), k in zip(groups, counts):
        if not labeled <= k <= len(idx):
            raise ValueError(f"Preference {list(w)}: asked for {k} trajectories ({labeled} labelled) of {len(idx)}.")
        flags = np.zeros(k, dtype=bool)
        flags[rng.choice(k, size=labeled, replace=False)] = True
        keep.append(idx[:k])
        annotated.append(flags)
    out = demos.select(np.concatenate(keep))
    out.label = out.preference.copy()
    out.annotated = np.concatenate(annotated)
    return out


def every_nth_step(demos: Demonstrations, n: int) -> Demonstrations:
    """Every n-th transition of each trajectory, from its first (GAIL's and IQ-Learn's subsampled demonstrations,
    Ho & Ermon 2016). A trajectory's end flag survives only where its last step is kept."""
    if n < 1:
        raise ValueError(f"every {n}-th step: n must be at least 1.")
    keep = np.concatenate([np.arange(s, s + length, n) for s, length in zip(demos.starts, demos.lengths)])
    per_step = {k: getattr(demos, k)[keep] for k in ("obs", "act", "reward", "next_obs", "terminated", "truncated")}
    lengths = (demos.lengths + n - 1) // n
    return Demonstrations(env_id=demos.env_id, **per_step, lengths=lengths, preference=demos.preference,
                          label=demos.label, annotated=demos.annotated)


REGIMES = ("as-is", "full", "low", "one-percent", "noisy", "imbalanced:x,y,z", "demos:k", "demos:k/n")


def apply_regime(demos: Demonstrations, regime: str, seed: int = 0) -> Demonstrations:
    """The named regime of the paper applied to ``demos`` (the command line's ``--regime``).

    ``as-is`` keeps the file's labels; ``full``; ``low`` = 10 per preference, 1 labelled; ``one-percent``
    = 100 per preference, 1 labelled; ``noisy`` = ``low`` with Table 4's wrong labels;
    ``imbalanced:x,y,z`` = Figure 9's counts, 1 labelled each; ``demos:k`` = the first k of each preference,
    all labelled (Chapter 6's demonstration count), ``demos:k/n`` = those with every n-th step only.
    ``seed`` picks the labelled ones.
    """
    if regime == "as-is":
        return demos
    if regime == "full":
        return full(demos)
    if regime == "low":
        return subsample(demos, 10, 1, seed)
    if regime == "one-percent":
        return subsample(demos, 100, 1, seed)
    if regime == "noisy":
        return noisy(subsample(demos, 10, 1, seed))
    if regime.startswith("imbalanced:"):
        return imbalanced(demos, [int(c) for c in regime.split(":", 1)[1].split(",")], 1, seed)
    if regime.startswith("demos:"):
        k, _, n = regime.split(":", 1)[1].partition("/")
        if not k.isdigit() or not (n.isdigit() or n == ""):
            raise ValueError(f"Regime {regime!r}: write demos:k or demos:k/n, with whole numbers.")
        first = imbalanced(demos, [int(k)] * len(_groups(demos)), int(k), seed)
        return every_nth_step(first, int(n)) if n else first
    raise ValueError(f"Unknown annotation regime {regime!r}; choose one of {REGIMES}.")


def label_preferences(regime: str, preferences) -> list:
    """The preferences a learner is told under ``regime``: Table 4's wrong ones for ``noisy``, else the true ones."""
    if regime != "noisy":
        return [list(map(float, w)) for w in preferences]
    table = {preference_key(k): v for k, v in TABLE4_NOISY_2D.items()}
    try:
        return [list(table[preference_key(w)]) for w in np.asarray(preferences, dtype=float)]
    except KeyError as err:
        raise ValueError(f"Table 4 gives no misspecified label for preference {list(err.args[0])}.") from None
