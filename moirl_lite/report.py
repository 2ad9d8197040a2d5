"""Results files into the book's tables: the paper's numbers, per-preference cells, Table 5's layout, ablations.

A chapter calls one function per table and displays the Markdown it returns; the bookkeeping lives here, with
unit tests on small results files (``tests/test_report.py``). The paper's numbers are data, cited by table.
Used by Chapter 6 (Table 5 and the locomotion diagnosis).
"""

from __future__ import annotations

import numpy as np

from .experiment import mean_std, read_runs

#: Table 5 of the paper: mean normalized return per training preference.
PAPER_TABLE5 = {
    "halfcheetah": {"MOIQ": [0.94, 1.02, 0.93], "GAIL": [0.73, 0.69, 0.59], "IQ": [0.01, 0.03, 0.18]},
    "walker": {"MOIQ": [0.99, 0.79, 0.85], "GAIL": [0.36, 0.53, 0.96], "IQ": [0.99, 0.96, 0.90]},
    "hopper": {"MOIQ": [0.84, 1.27, 0.97], "GAIL": [1.05, 1.38, 1.01], "IQ": [0.92, 1.30, 1.01]},
}
TITLE = {"halfcheetah": "Mo-HalfCheetah", "walker": "Mo-Walker", "ant": "Mo-Ant", "hopper": "Mo-Hopper",
         "humanoid": "Mo-Humanoid"}


def maybe_runs(pattern: str, root=None) -> list[dict] | None:
    """:func:`~moirl_lite.experiment.read_runs`, or None where nothing has run yet."""
    try:
        return read_runs(pattern, root)
    except FileNotFoundError:
        return None


def iq_runs(task: str, n_prefs: int, root=None) -> list[dict] | None:
    """IQ-Learn's one file per preference and seed, merged into one held-out test per seed (Table 5's IQ row)."""
    files = [maybe_runs(f"mujoco/{task}/iq_pref{j}_seed*.json", root) for j in range(n_prefs)]
    if any(f is None for f in files):
        return None
    seeds = min(len(f) for f in files)
    keys = ("normalized_return", "vector_return", "length")
    return [{"results": {"test": {k: [files[j][s]["results"]["test"][k][0] for j in range(n_prefs)] for k in keys}}}
            for s in range(seeds)]


def normalized(runs: list[dict] | None, which: str = "test") -> np.ndarray | None:
    """Seeds × preferences normalized returns: ``test`` (held-out episodes) or ``best`` (the ones that chose it)."""
    return None if runs is None else np.array([r["results"][which]["normalized_return"] for r in runs], dtype=float)


def per_pref(values) -> str:
    """``"a, b, c"``: the mean over seeds of a seeds × preferences array, per preference."""
    return ", ".join(f"{v:.2f}" for v in np.mean(values, axis=0))


def cell(values, j: int) -> str:
    """Preference ``j``'s mean over seeds, ``± std`` when there is more than one seed."""
    m, s = mean_std(values)
    return f"{m[j]:.2f}" + (f" ± {s[j]:.2f}" if len(values) > 1 else "")


def table5(task: str, prefs, learners: dict[str, np.ndarray | None], paper: dict[str, str] | None = None) -> str:
    """Table 5's layout for one task: a row per learner, our mean ± std beside the paper's cell per preference.

    ``learners`` maps a row name to its seeds × preferences array (None: not run yet); ``paper`` maps a row name
    to its name in :data:`PAPER_TABLE5` (paper rows without ours, such as GAIL, are shown with their numbers)."""
    cited_rows = PAPER_TABLE5.get(task, {})
    paper = paper or {}
    rows = [f"| {TITLE.get(task, task)} | seeds | " + " | ".join(f"{w} ours | {w} paper" for w in prefs) + " |",
            "|---|---|" + "---|---|" * len(prefs)]
    for name, values in learners.items():
        theirs = cited_rows.get(paper.get(name, ""), [None] * len(prefs))
        cited = lambda j: "–" if theirs[j] is None else f"{theirs[j]}"
        if values is None:
            rows.append(f"| {name} | 0 | " + " | ".join(f"not run | {cited(j)}" for j in range(len(prefs))) + " |")
        else:
            rows.append(f"| {name} | {len(values)} | " +
                        " | ".join(f"{cell(values, j)} | {cited(j)}" for j in range(len(prefs))) + " |")
    for name, values in cited_rows.items():
        if name not in paper.values():
            rows.append(f"| {name} (paper only) | – | " + " | ".join(f"– | {v}" for v in values) + " |")
    return "\n".join(rows)


def ablation_table(task: str, prefs, runs: dict[str, list[dict] | None]) -> str:
    """One row per change, held-out normalized return per preference (mean ± std over seeds) and its seeds.

    ``runs`` maps a change (the first is the baseline) to its results files; None: not run yet."""
    rows = [f"| {TITLE.get(task, task)}: change | seeds | " + " | ".join(str(w) for w in prefs) + " | mean |",
            "|---|---|" + "---|" * (len(prefs) + 1)]
    for change, files in runs.items():
        values = normalized(files)
        if values is None:
            rows.append(f"| {change} | 0 | " + " | ".join("not run" for _ in prefs) + " | – |")
        else:
            rows.append(f"| {change} | {len(values)} | " + " | ".join(cell(values, j) for j in range(len(prefs)))
                        + f" | {values.mean():.2f} |")
    return "\n".join(rows)


def learning_curve(run: dict) -> tuple[np.ndarray, np.ndarray]:
    """A run's periodic evaluations as steps and normalized return per preference (Table 5's normalization,
    by the random and expert scores its held-out test used)."""
    from .evaluate import normalized_scores

    test, history = run["results"]["test"], run["results"]["history"]
    steps = np.array([h["step"] for h in history])
    scores = np.array([h["scalar_return"] for h in history], dtype=float)
    return steps, np.asarray(normalized_scores(scores, test["random_score"], test["expert_score"]))


def mean_curve(runs: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Steps and the normalized return averaged over preferences and seeds (the shortest run's steps)."""
    curves = [learning_curve(r) for r in runs]
    k = min(len(steps) for steps, _ in curves)
    return curves[0][0][:k], np.mean([values[:k].mean(1) for _, values in curves], axis=0)
