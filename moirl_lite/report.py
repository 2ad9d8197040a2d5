"""Results files into the book's tables: the paper's numbers, per-preference cells, Tables 1, 2, 5 and 6, IQM rows, ablations.

A chapter calls one function per table and displays the Markdown it returns; the bookkeeping lives here, with
unit tests on small results files (``tests/test_report.py``). The paper's numbers are data, cited by table.
Used by Chapter 4 (DST's Table 5 row), Chapter 5 (the annotation regimes) and Chapter 6 (Table 5 and the locomotion diagnosis).
"""

from __future__ import annotations

import re

import numpy as np

from .experiment import mean_std, read_runs

#: Table 5 of the paper: mean normalized return per training preference.
PAPER_TABLE5 = {
    "halfcheetah": {"MOIQ": [0.94, 1.02, 0.93], "GAIL": [0.73, 0.69, 0.59], "IQ": [0.01, 0.03, 0.18]},
    "walker": {"MOIQ": [0.99, 0.79, 0.85], "GAIL": [0.36, 0.53, 0.96], "IQ": [0.99, 0.96, 0.90]},
    "hopper": {"MOIQ": [0.84, 1.27, 0.97], "GAIL": [1.05, 1.38, 1.01], "IQ": [0.92, 1.30, 1.01]},
    "ant": {"MOIQ": [0.99, 0.91, 0.83], "GAIL": [1.06, 1.0, 0.87], "IQ": [0.89, 0.74, 1.03]},
    "humanoid": {"MOIQ": [1.03, 0.81, 0.59, 0.64, 0.58], "GAIL": [0.05, 0.06, 0.03, 0.04, 0.05],
                 "IQ": [0.02, 0.02, 0.05, 0.15, -0.04]},
}
#: Table 6 of the paper: (HV, EUM) of the transfer sweep with β = 5, then with β = 0.
PAPER_TABLE6 = {
    "halfcheetah": ((3462.93, 5473.24), (3420.29, 5417.02)),
    "walker": ((4160.45, 2597.17), (3927.60, 2506.19)),
    "hopper": ((1772.06, 1841.25), (1129.97, 1536.20)),
    "ant": ((9904.36, 1449.21), (9736.95, 1452.92)),
}
#: Table 1 (NMI, ENT) and Table 2 (normalized return per preference) of MOIQ-PA, low annotation.
PAPER_TABLE1 = {"dst": (0.98, 0.03), "halfcheetah": (0.48, 0.37), "walker": (0.97, 0.02), "hopper": (1.0, 0.0),
                "ant": (0.74, 0.25), "humanoid": (0.06, 0.84)}
PAPER_TABLE2 = {"halfcheetah": [0.74, 0.99, 0.86], "walker": [1.04, 0.93, 0.87], "hopper": [0.66, 1.02, 0.85],
                "ant": [0.85, 0.87, 1.01], "humanoid": [1.06, 0.78, 0.63, 0.67, 0.74]}
PAPER_LATENT = {  # Table 1's InfoGAIL and Ess-InfoGAIL cells (NMI, ENT) and Table 2's Ess-InfoGAIL row, per robot
    "halfcheetah": {"InfoGAIL": "NMI 0.34 ± 0.23, ENT 0.57 ± 0.16; not in Table 2",
                    "Ess-InfoGAIL (low)": "NMI 0.33 ± 0.28, ENT 0.34 ± 0.10; 0.02, 0.01, −0.09"},
    "walker": {"InfoGAIL": "NMI 0.36 ± 0.27, ENT 0.37 ± 0.07; not in Table 2",
               "Ess-InfoGAIL (low)": "NMI 0.38 ± 0.34, ENT 0.33 ± 0.12; 0.02, 0.00, 0.39"},
    "hopper": {"InfoGAIL": "NMI 0.97 ± 0.04, ENT 0.02 ± 0.04; not in Table 2",
               "Ess-InfoGAIL (low)": "NMI 0.80 ± 0.18, ENT 0.19 ± 0.19; Table 2's row is missing from our copy"},
    "ant": {"InfoGAIL": "NMI 0.00 ± 0.01, ENT 0.51 ± 0.07; not in Table 2",
            "Ess-InfoGAIL (low)": "NMI 0 ± 0, ENT 0.54 ± 0; 0.28, 0.01, −0.44"},
    "humanoid": {"InfoGAIL": "NMI 0.01 ± 0.01, ENT 0.93 ± 0.11; not in Table 2",
                 "Ess-InfoGAIL (low)": "NMI 0.04 ± 0.05, ENT 0.92 ± 0.11; Table 2's row is missing from our copy"},
}
TITLE = {"halfcheetah": "Mo-HalfCheetah", "walker": "Mo-Walker", "ant": "Mo-Ant", "hopper": "Mo-Hopper",
         "humanoid": "Mo-Humanoid"}


def maybe_runs(pattern: str, root=None) -> list[dict] | None:
    """:func:`~moirl_lite.experiment.read_runs`, or None where nothing has run yet."""
    try:
        return read_runs(pattern, root)
    except FileNotFoundError:
        return None


def iq_runs(folder: str, n_prefs: int, root=None) -> list[dict] | None:
    """IQ-Learn's runs under ``results/<folder>/``, one per seed with every preference (Table 5's IQ row)."""
    return single_preference_runs(folder, "iq", n_prefs, root)


def _file_seed(run: dict) -> int:
    """The seed a results file's name ends with, ``..._seed<s>.json``."""
    return int(re.search(r"_seed(\d+)\.json$", run["path"]).group(1))


def _preference_files(folder: str, learner: str, n_prefs: int, root=None) -> list[list[dict]] | None:
    """``<learner>_pref<j>_seed<s>.json`` under ``results/<folder>/`` for each preference j, aligned by seed:
    ``files[j][k]`` is preference j's file of the k-th seed that every preference has. None if a preference
    has no file."""
    files = [maybe_runs(f"{folder}/{learner}_pref{j}_seed*.json", root) for j in range(n_prefs)]
    if any(f is None for f in files):
        return None
    by_seed = [{_file_seed(r): r for r in f} for f in files]
    common = sorted(set.intersection(*(set(d) for d in by_seed)))
    return [[d[s] for s in common] for d in by_seed]


def single_preference_runs(folder: str, learner: str, n_prefs: int, root=None) -> list[dict] | None:
    """A one-preference learner's files ``<learner>_pref<j>_seed<s>.json`` under ``results/<folder>/``
    (``"dst"``, ``"mujoco/walker"``), merged into one run per seed with every preference (Table 5's IQ and GAIL
    rows; Chapters 4 and 6).

    Each evaluation block the files have (``test``, ``best``, ``final``) is merged; None where a preference has
    not run yet."""
    files = _preference_files(folder, learner, n_prefs, root)
    if files is None:
        return None
    seeds = len(files[0])  # aligned: every preference has these seeds
    keys = ("normalized_return", "vector_return", "length", "expert_score")

    def merged(s: int, block: str) -> dict:
        return {k: [files[j][s]["results"][block][k][0] for j in range(n_prefs)]
                for k in keys if k in files[0][s]["results"][block]}

    blocks = [b for b in ("test", "best", "final") if b in files[0][0]["results"]]
    return [{"results": {b: merged(s, b) for b in blocks}, "provenance": files[0][s].get("provenance", {})}
            for s in range(seeds)]


def single_preference_scores(folder: str, learner: str, n_prefs: int, root=None) -> np.ndarray | None:
    """Seeds × preferences held-out normalized returns of a one-preference learner's files
    ``<learner>_pref<j>_seed<s>.json``, NaN where a seed has not run that preference: Table 5's GAIL row while
    its runs land one at a time (Chapter 6). None if no preference has run."""
    files = [maybe_runs(f"{folder}/{learner}_pref{j}_seed*.json", root) or [] for j in range(n_prefs)]
    by_seed = [{_file_seed(r): r["results"]["test"]["normalized_return"][0] for r in f} for f in files]
    seeds = sorted(set().union(*by_seed))
    if not seeds:
        return None
    return np.array([[d.get(s, np.nan) for d in by_seed] for s in seeds], dtype=float)


def best_within(folder: str, learner: str, n_prefs: int, max_step: int, root=None) -> np.ndarray | None:
    """Seeds × preferences: a one-preference learner's best periodic evaluation up to ``max_step`` environment
    steps, as a normalized return (against its file's random and expert scores). Table 5's "best" protocol at a
    smaller budget, read from the learning curve (Chapter 6: IQ-Learn at the steps per preference MOIQ had).
    Like every "best" score it reuses the episodes that chose it. None where a preference has not run yet."""
    files = _preference_files(folder, learner, n_prefs, root)
    if files is None:
        return None

    def best(run: dict) -> float:
        steps, values = learning_curve(run)
        if not (steps <= max_step).any():
            raise ValueError(f"no evaluation at or before step {max_step} in {folder}/{learner}_pref*.")
        return float(values[steps <= max_step, 0].max())

    seeds = len(files[0])  # aligned: every preference has these seeds
    return np.array([[best(files[j][s]) for j in range(n_prefs)] for s in range(seeds)])


def imitates(runs: list[dict], expert_scores, which: str = "test") -> list[bool]:
    """For each run, whether it was scored against these expert scores (the 1 of normalized return): whether it
    imitated today's demonstrations. A task whose experts were retrained keeps its earlier runs, each normalized
    by the experts it imitated, until they are rerun; Chapter 6 says which rows those are."""
    return [np.allclose(r["results"][which]["expert_score"], expert_scores, rtol=1e-6) for r in runs]


def normalized(runs: list[dict] | None, which: str = "test") -> np.ndarray | None:
    """Seeds × preferences normalized returns: ``test`` (held-out episodes) or ``best`` (the ones that chose it).

    ``periodic``: the held-out test of the network the periodic evaluations chose, also in a run whose network
    was chosen by validation episodes (``--select-episodes``, :func:`~moirl_lite.experiment.select_network`);
    a run without that selection has only this one, its ``test``. Chapter 6 compares settings by it.
    """
    if runs is None:
        return None
    if which == "periodic":
        return np.array([r["results"].get("selection", {}).get("periodic_best_test")
                         or r["results"]["test"]["normalized_return"] for r in runs], dtype=float)
    return np.array([r["results"][which]["normalized_return"] for r in runs], dtype=float)


def selected(runs: list[dict] | None) -> np.ndarray | None:
    """Seeds × preferences held-out returns of the runs whose network validation episodes chose (None: none did)."""
    chosen = [r for r in runs or [] if "selection" in r["results"]]
    return normalized(chosen) if chosen else None


def per_pref(values) -> str:
    """``"a, b, c"``: the mean over seeds of a seeds × preferences array, per preference."""
    return ", ".join(f"{v:.2f}" for v in np.mean(values, axis=0))


def cell(values, j: int) -> str:
    """Preference ``j``'s mean over seeds, ``± std`` when there is more than one seed; NaN entries (a seed
    that has not run this preference, :func:`single_preference_scores`) are left out, "not run" if all are."""
    column = np.asarray(values, dtype=float)[:, j]
    column = column[~np.isnan(column)]
    if column.size == 0:
        return "not run"
    m, s = mean_std(column)
    return f"{m:.2f}" + (f" ± {s:.2f}" if column.size > 1 else "")


def seed_count(values) -> str:
    """Table 5's "seeds" cell: how many seeds a row has, per preference where they differ ("1 / 0 / 0")."""
    counts = (~np.isnan(np.asarray(values, dtype=float))).sum(0)
    return str(counts[0]) if (counts == counts[0]).all() else " / ".join(map(str, counts))


def cells(values) -> str:
    """Every preference's :func:`cell` of a seeds × preferences array, joined as Markdown table cells."""
    return " | ".join(cell(values, j) for j in range(np.shape(values)[1]))


def table5(task: str, prefs, learners: dict[str, np.ndarray | None], paper: dict[str, str] | None = None) -> str:
    """Table 5's layout for one task: a row per learner, our mean ± std beside the paper's cell per preference.

    ``learners`` maps a row name to its seeds × preferences array (None: not run yet; NaN where a seed has not
    run a preference, :func:`single_preference_scores`); ``paper`` maps a row name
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
            rows.append(f"| {name} | {seed_count(values)} | " +
                        " | ".join(f"{cell(values, j)} | {cited(j)}" for j in range(len(prefs))) + " |")
    for name, values in cited_rows.items():
        if name not in paper.values():
            rows.append(f"| {name} (paper only) | – | " + " | ".join(f"– | {v}" for v in values) + " |")
    return "\n".join(rows)


def method_table(rows: dict[str, np.ndarray | None], prefs, paper: dict[str, str] | None = None,
                 label: str = "method") -> str:
    """A row per method: its seeds and mean ± std per preference (a seeds × preferences array; None: not run),
    and the paper's cell where ``paper`` names one (Chapter 4's Table 5 row for DST)."""
    names = [str(w) for w in prefs]
    head = f"| {label} | seeds | " + " | ".join(names) + (" | paper |" if paper else " |")
    lines = [head, "|---|---|" + "---|" * (len(names) + bool(paper))]
    for name, values in rows.items():
        row = " | ".join(["not run"] * len(names)) if values is None else cells(values)
        tail = f" {paper.get(name, '—')} |" if paper else ""
        lines.append(f"| {name} | {0 if values is None else len(values)} | {row} |" + tail)
    return "\n".join(lines)


def transfer_table(sweeps: dict[str, list[dict] | None], extra: tuple[str, dict[str, str]] | None = None,
                   label: str = "method", hv_digits: str = ".1f", eum_digits: str = ".2f") -> str:
    """Tables 3 and 6's layout: a row per learner, the transfer sweep's HV and EUM as mean ± std over seeds.

    ``sweeps`` maps a row name to its runs' ``results["sweep"]`` blocks (None: not run yet); ``extra`` is a
    last column, its title and a cell per row (Chapter 4 lists the treasures each seed's sweep reached)."""
    title, column = extra or ("", {})
    lines = [f"| {label} | seeds | HV | EUM |" + (f" {title} |" if extra else ""),
             "|---|---|---|---|" + ("---|" if extra else "")]
    for name, runs in sweeps.items():
        if not runs:
            cells = "0 | not run | not run"
        else:
            hv, eum = (np.array([s[k] for s in runs], dtype=float) for k in ("hv", "eum"))
            spread = len(runs) > 1
            cells = (f"{len(runs)} | {hv.mean():{hv_digits}}" + (f" ± {hv.std():{hv_digits}}" if spread else "")
                     + f" | {eum.mean():{eum_digits}}" + (f" ± {eum.std():{eum_digits}}" if spread else ""))
        lines.append(f"| {name} | {cells} |" + (f" {column.get(name, '–')} |" if extra else ""))
    return "\n".join(lines)


def swept_runs(folder: str, learner: str, root=None) -> list[dict] | None:
    """The runs ``<learner>_seed<s>.json`` under ``results/<folder>/`` whose best network has a transfer sweep
    of its own file, ``transfer_<learner>_seed<s>.json`` (the ``a7`` jobs), each with that sweep as its
    ``sweep``: what :func:`beta_pairs` reads (Table 6, Chapter 6.5). None where no run has both."""
    transfers = maybe_runs(f"{folder}/transfer_{learner}_seed*.json", root) or []
    sweeps = {_file_seed(r): r["results"]["sweep"] for r in transfers}
    runs = [{**r, "results": {**r["results"], "sweep": sweeps[_file_seed(r)]}}
            for r in maybe_runs(f"{folder}/{learner}_seed*.json", root) or [] if _file_seed(r) in sweeps]
    return runs or None


def beta_pairs(task: str, runs5: list[dict] | None, runs0: list[dict] | None, beta: float = 5) -> dict | None:
    """Table 6's β ablation, seed by seed: the seeds run with both β = 5 and β = 0, each pair's sweep and
    held-out scores, and the mean HV and EUM ratios β = 0 / β = 5 beside the paper's (Chapter 6.5).
    ``beta`` names the penalty of ``runs5`` where it is not the paper's 5 (the paper's ratio stays β = 5's).

    Returns None where no seed has both runs. ``rows`` is the per-seed Markdown table; ``test5`` and ``test0``
    are the paired seeds' mean held-out returns per preference."""
    by_seed = [{r["provenance"]["seed"]: r["results"] for r in runs or []} for runs in (runs5, runs0)]
    seeds = sorted(set(by_seed[0]) & set(by_seed[1]))
    if not seeds:
        return None
    pairs = [(by_seed[0][s], by_seed[1][s]) for s in seeds]
    hv5, hv0, eum5, eum0 = (np.mean([p[b]["sweep"][k] for p in pairs]) for k in ("hv", "eum") for b in (0, 1))
    scores = lambda r: ", ".join(f"{v:.2f}" for v in r["test"]["normalized_return"])
    penalty = f"β = {beta:g}"
    rows = [f"| task | seed | HV {penalty} (10⁶) | HV β = 0 (10⁶) | EUM {penalty} | EUM β = 0 | "
            f"test return {penalty} | test return β = 0 |", "|---|---|---|---|---|---|---|---|"]
    rows += [f"| {TITLE.get(task, task)} | {s} | {a['sweep']['hv'] / 1e6:.1f} | {b['sweep']['hv'] / 1e6:.1f} | "
             f"{a['sweep']['eum']:.0f} | {b['sweep']['eum']:.0f} | {scores(a)} | {scores(b)} |"
             for s, (a, b) in zip(seeds, pairs)]
    gap_seed, (a, b) = max(zip(seeds, pairs), key=lambda sp: sp[1][0]["sweep"]["hv"] - sp[1][1]["sweep"]["hv"])
    (p_hv5, p_eum5), (p_hv0, p_eum0) = PAPER_TABLE6.get(task, ((np.nan, np.nan), (np.nan, np.nan)))
    tests = [np.mean([p[b]["test"]["normalized_return"] for p in pairs], axis=0) for b in (0, 1)]
    return {"seeds": len(seeds), "beta": beta, "rows": "\n".join(rows), "hv": hv0 / hv5, "eum": eum0 / eum5,
            "test5": tests[0], "test0": tests[1],
            "paper_hv": p_hv0 / p_hv5, "paper_eum": p_eum0 / p_eum5,
            "hv_wins": int(sum(p[0]["sweep"]["hv"] > p[1]["sweep"]["hv"] for p in pairs)),
            "worst": f"seed {gap_seed}, where β = 0 scores {scores(b)} against {scores(a)} and keeps "
                     f"{b['sweep']['hv'] / a['sweep']['hv']:.2f} of the HV"}


def beta_verdict(task: str, pairs: dict | None) -> str:
    """Which way the consensus penalty goes on ``task``, in words, from :func:`beta_pairs` (Table 6, Chapter 6.5)."""
    if pairs is None:
        return f"on {TITLE.get(task, task)} it has not run yet"
    hv = "higher" if pairs["hv"] < 1 else "not higher"
    gap = np.mean(pairs["test5"]) - np.mean(pairs["test0"])
    seeds = f"{pairs['seeds']} seed{'s' if pairs['seeds'] > 1 else ''}"
    beta = pairs.get("beta", 5)
    seeds, paper = (seeds, "paper") if beta == 5 else (f"{seeds}, β = {beta:g}", "paper, β = 5")
    return (f"on {TITLE.get(task, task)} ({seeds}) the transfer HV with consensus is {hv} than without (β = 0 keeps "
            f"{pairs['hv']:.2f} of it, EUM {pairs['eum']:.2f}; {paper}: {pairs['paper_hv']:.2f}), and the held-out "
            f"return is {per_pref([pairs['test5']])} with it against {per_pref([pairs['test0']])} without "
            f"({gap:+.2f} on average)")


def beta_summary(pairs: dict[str, dict]) -> str:
    """One row per task of :func:`beta_pairs`: HV wins and the ratios β = 0 / β = 5, ours beside the paper's
    (which is β = 5's whatever the pairs' β)."""
    penalty = "β = {:g}".format(next(iter(pairs.values()), {}).get("beta", 5))
    rows = [f"| task | paired seeds | {penalty} has the higher HV | HV ratio β=0/{penalty.replace(' ', '')}, ours "
            "| paper, β = 5 | EUM ratio, ours | paper |", "|---|---|---|---|---|---|---|"]
    rows += [f"| {TITLE.get(t, t)} | {v['seeds']} | {v['hv_wins']} of {v['seeds']} | {v['hv']:.2f} | "
             f"{v['paper_hv']:.2f} | {v['eum']:.2f} | {v['paper_eum']:.2f} |" for t, v in pairs.items()]
    return "\n".join(rows)


def nmi_ent(runs: list[dict] | None) -> str:
    """Table 1's cell over runs' ``disentanglement`` blocks: ``"NMI ± sd / ENT ± sd"``; ``"—"`` with none."""
    if not runs:
        return "—"
    (n, dn), (e, de) = (mean_std([r["results"]["disentanglement"][k] for r in runs]) for k in ("nmi", "ent"))
    return f"{n:.2f} ± {dn:.2f} / {e:.2f} ± {de:.2f}"


def regime_table(regimes: dict[str, list[dict]], prefs, mean_action: dict[str, list[dict]] | None = None,
                 paper: dict[str, str] | None = None) -> str:
    """MOIQ-PA's annotation regimes (Tables 1, 2 and 4 on one row each, Chapter 5): NMI / ENT of the policy's
    mean action and of sampled actions, the best network's normalized return per preference, the final
    network's worst preference, and the paper's cells."""
    mean_action, paper = mean_action or {}, paper or {}
    rows = ["| regime | seeds | NMI / ENT, mean action | NMI / ENT, sampled | " + " | ".join(map(str, prefs))
            + " | final network (worst pref.) | paper |", "|---|---|---|---|" + "---|" * len(prefs) + "---|---|"]
    for name, runs in regimes.items():
        best = normalized(runs, "best")
        m, sd = mean_std(normalized(runs, "final").min(axis=1))
        rows.append(f"| {name} | {len(runs)} | {nmi_ent(mean_action.get(name))} | {nmi_ent(runs)} | "
                    + cells(best) + f" | {m:.2f} ± {sd:.2f} | "
                    + f"{paper.get(name, '—')} |")
    return "\n".join(rows)


def latent_code_table(methods: dict[str, list[dict] | None], prefs, paper: dict[str, str] | None = None) -> str:
    """InfoGAIL and Ess-InfoGAIL on one row each (Tables 1 and 2, Chapter 5): NMI / ENT under both protocols
    (their files keep both in ``disentanglement``), the best network's held-out normalized return per preference
    (InfoGAIL's with each preference played by its best-matched code, ``experiment.match_codes``) and the
    paper's cells. None: not run yet."""
    paper = paper or {}
    rows = ["| method | seeds | NMI / ENT, mean action | NMI / ENT, sampled | " + " | ".join(map(str, prefs))
            + " | paper |", "|---|---|---|---|" + "---|" * len(prefs) + "---|"]
    for name, runs in methods.items():
        if not runs:
            rows.append(f"| {name} | 0 | not run | not run | " + " | ".join("–" for _ in prefs)
                        + f" | {paper.get(name, '—')} |")
            continue
        view = lambda protocol: [{"results": {"disentanglement": r["results"]["disentanglement"][protocol]}}
                                 for r in runs]
        rows.append(f"| {name} | {len(runs)} | {nmi_ent(view('mean action'))} | {nmi_ent(view('sampled'))} | "
                    + cells(normalized(runs)) + f" | {paper.get(name, '—')} |")
    return "\n".join(rows)


def annotation_table(regimes: dict[str, list[dict]], prefs) -> str:
    """How many trajectories each regime labelled, the best network's normalized return per preference, and
    the posterior's accuracy on the unlabelled ones at the end of training (Chapter 5's 1 % and imbalance)."""
    rows = ["| regime | seeds | trajectories (annotated) | " + " | ".join(map(str, prefs))
            + " | posterior accuracy at the end |", "|---|---|---|" + "---|" * len(prefs) + "---|"]
    for name, runs in regimes.items():
        best, res = normalized(runs, "best"), runs[0]["results"]
        accuracy = np.mean([r["results"]["history"][-1]["posterior_accuracy"] for r in runs])
        rows.append(f"| {name} | {len(runs)} | {res['trajectories']} ({res['annotated']}) | "
                    + cells(best) + f" | {accuracy:.2f} |")
    return "\n".join(rows)


def iqm_table(table5: dict[str, dict[str, np.ndarray | None]], reps: int | None = None, seed: int = 0) -> str:
    """The IQM rows of Chapter 6.7 (Agarwal et al. 2021): per task and learner, the interquartile mean of its
    seeds × preferences normalized returns, a 95 % stratified-bootstrap interval over ``reps`` resamples
    (default 2 000, 200 in fast mode), and the plain mean. A seed that has not run every preference (NaN) is
    left out."""
    from .config import budget
    from .metrics import iqm, iqm_interval

    reps = budget(2000, 200) if reps is None else reps
    rows = ["| task | algorithm | runs × preferences | IQM | 95 % bootstrap interval | mean |",
            "|---|---|---|---|---|---|"]
    for task, learners in table5.items():
        for name, values in learners.items():
            if values is not None:  # only the seeds that have run every preference
                values = values[~np.isnan(values).any(1)]
            if values is None or not len(values):
                continue
            interval = "– (one run)"
            if len(values) > 1:
                interval = "[{:.2f}, {:.2f}]".format(*iqm_interval(values, reps=reps, seed=seed))
            rows.append(f"| {TITLE.get(task, task)} | {name} | {values.shape[0]} × {values.shape[1]} | "
                        f"{iqm(values):.2f} | {interval} | {values.mean():.2f} |")
    return "\n".join(rows)


def iqm_apart(a: np.ndarray, b: np.ndarray, reps: int | None = None, seed: int = 0) -> bool | None:
    """Whether two rows' 95 % bootstrap intervals of the IQM (:func:`iqm_table`'s) do not overlap, so that which
    one is ahead is more than the seeds' spread (Chapter 6.4, MOIQ against IQ-Learn at 300 k steps in all).
    None where a row has one run: it has no interval (as :func:`iqm_table` shows it)."""
    from .config import budget
    from .metrics import iqm_interval

    if min(len(a), len(b)) < 2:
        return None
    reps = budget(2000, 200) if reps is None else reps
    (lo_a, hi_a), (lo_b, hi_b) = (iqm_interval(v, reps=reps, seed=seed) for v in (a, b))
    return lo_a > hi_b or lo_b > hi_a


def cross_scores(vector_returns, labels, prefs) -> np.ndarray:
    """Each demonstrator's gait scored by every training preference: entry (i, j) is the mean ω_jᵀR over the
    episodes labelled ω_i. Normalized return takes the diagonal as its 1; an entry above its column's diagonal
    is another expert's gait that does better on ω_j than ω_j's own expert, so no reward makes every expert
    optimal for its ω, as Eq. 5's consensus assumes (Chapter 6.2)."""
    R, labels, W = np.asarray(vector_returns, float), np.asarray(labels, float), np.asarray(prefs, float)
    rows = []
    for w in W:
        mine = np.all(np.isclose(labels, w), axis=1)
        if not mine.any():
            raise ValueError(f"No episode is labelled {w.tolist()}.")
        rows.append((R[mine] @ W.T).mean(0))
    return np.array(rows)


def dominated(scores: np.ndarray) -> list[tuple[int, int, float]]:
    """The (j, i, ratio) of :func:`cross_scores` where expert i's gait beats expert j on ω_j, ratio M[i, j] / M[j, j]
    (for a positive diagonal), largest gain first."""
    M = np.asarray(scores, float)
    found = [(j, i, M[i, j] / M[j, j]) for j in range(len(M)) for i in range(len(M))
             if i != j and M[i, j] > M[j, j] and M[j, j] > 0]
    return sorted(found, key=lambda f: -f[2])


def moiq_level(task: str) -> np.ndarray:
    """The level MOIQ's held-out cell should reach per preference: 0.9, or the paper's Table 5 cell less 0.1
    where that is lower (Chapter 6.4)."""
    return np.minimum(0.9, np.asarray(PAPER_TABLE5[task]["MOIQ"]) - 0.1)


def below_level(values: np.ndarray, task: str, prefs) -> list[str]:
    """The preferences whose mean over seeds is below :func:`moiq_level` (empty: every one reaches it)."""
    return [str(w) for w, v, bar in zip(prefs, np.mean(values, axis=0), moiq_level(task)) if v < bar]


def _pref_index(test: dict, pref) -> int:
    """Where ``pref`` is among a ``test`` block's preferences (a single-preference run has one)."""
    return [list(map(float, w)) for w in test["preferences"]].index(list(map(float, pref)))


def gap_split(test: dict, pref, limit: int = 1000) -> tuple[float, float]:
    """Where a held-out cell's shortfall from the expert goes (Chapter 6.4): to episodes that end early, and to a
    lower return per step. With S the mean return of episodes of mean length L, E the expert's, R the random
    policy's, and S·T/L what the same rate would have returned over the whole ``limit`` T,

        1 − (S − R)/(E − R) = (S·T/L − S)/(E − R) + (E − S·T/L)/(E − R)    ("falls" + "rate").

    ``pref`` picks the cell from the ``test`` block's preferences. Returns (falls, rate)."""
    j = _pref_index(test, pref)
    S, L, E, R = (test[k][j] for k in ("scalar_return", "length", "expert_score", "random_score"))
    whole = S * limit / L
    return (whole - S) / (E - R), (E - whole) / (E - R)


def gap_table(rows: dict[str, list[dict] | None], pref, limit: int = 1000) -> tuple[str, dict[str, np.ndarray]]:
    """One cell's shortfall, split by :func:`gap_split`, for each row of runs (Chapter 6.4): the held-out
    normalized return, mean episode length, and the parts lost to falls and to a lower rate, means over seeds.

    Returns the Markdown and, per row that has runs, its (falls, rate) means."""
    lines = ["| learner | seeds | held-out | mean length | lost to falls | lost to a lower rate |",
             "|---|---|---|---|---|---|"]
    split = {}
    for name, runs in rows.items():
        if not runs:
            lines.append(f"| {name} | 0 | not run | – | – | – |")
            continue
        tests = [r["results"]["test"] for r in runs]
        j = [_pref_index(t, pref) for t in tests]
        held = np.mean([t["normalized_return"][i] for t, i in zip(tests, j)])
        length = np.mean([t["length"][i] for t, i in zip(tests, j)])
        split[name] = np.mean([gap_split(t, pref, limit) for t in tests], axis=0)
        lines.append(f"| {name} | {len(runs)} | {held:.2f} | {length:.0f} | {split[name][0]:.2f} | "
                     f"{split[name][1]:.2f} |")
    return "\n".join(lines), split


def step_rates(test: dict, pref, healthy: float = 1.0) -> np.ndarray:
    """A held-out cell's return per step on each objective, less the healthy reward that every objective carries
    (Chapter 6.4): R / L − healthy, with R the cell's mean vector return and L its mean episode length. Which
    objective a lower rate (:func:`gap_split`) comes from. The step that falls earns no healthy reward, so a cell
    whose episodes fall reads at most healthy / L low."""
    j = _pref_index(test, pref)
    return np.asarray(test["vector_return"][j], float) / test["length"][j] - healthy


def rate_table(rows: dict[str, list[dict] | None], pref, objectives, experts: dict[str, np.ndarray] | None = None,
               healthy: float = 1.0) -> tuple[str, dict[str, np.ndarray]]:
    """:func:`step_rates` of one cell for each row of runs, means over seeds, under the ``experts``' own rates
    (name -> per-objective rates, e.g. from their demonstrations) (Chapter 6.4).

    Returns the Markdown and, per row that has runs, its mean rates."""
    lines = [f"| learner | seeds | {' | '.join(objectives)} |", "|---|---|" + "---|" * len(objectives)]
    lines += [f"| {name} | – | {' | '.join(f'{v:.2f}' for v in rates)} |" for name, rates in (experts or {}).items()]
    rates = {}
    for name, runs in rows.items():
        if not runs:
            lines.append(f"| {name} | 0 | {' | '.join('–' for _ in objectives)} |")
            continue
        rates[name] = np.mean([step_rates(r["results"]["test"], pref, healthy) for r in runs], axis=0)
        lines.append(f"| {name} | {len(runs)} | {' | '.join(f'{v:.2f}' for v in rates[name])} |")
    return "\n".join(lines), rates


def reward_check_table(checks: dict[str, dict | None], experts: list[str]) -> tuple[str, dict[str, tuple[int, int]]]:
    """:func:`moirl_lite.consensus.reward_check` of each run (name -> its ``reward_check`` block, or None): per
    preference, each expert's demonstrations under the run's learned reward and under the true one, the row's
    largest in bold, and where the check played it, the run's own policy under both (Chapter 6.4; Eq. 5/6's
    premise: each expert is best under its own ω).

    Returns the Markdown and, per run that has a check, how many preferences rank their own expert first under
    the learned reward and under the true one."""
    heads = [f"{kind}: {e}" for kind in ("learned", "true") for e in experts]
    lines = [f"| run | ω | {' | '.join(heads)} | own expert first (learned / true) | own policy (learned / true) |",
             "|---|---|" + "---|" * (2 * len(experts) + 2)]
    bold = lambda row: [f"**{v:.0f}**" if k == int(np.argmax(row)) else f"{v:.0f}" for k, v in enumerate(row)]
    yes = lambda flag: "yes" if flag else "no"
    counts = {}
    for name, check in checks.items():
        if check is None:
            lines.append(f"| {name} | – | not run |" + " |" * (2 * len(experts) + 1))
            continue
        n = len(check["preferences"])
        policy = [f"{a:.0f} / {b:.0f}" for a, b in zip(check.get("policy_learned", []), check.get("policy_true", []))]
        policy += ["–"] * (n - len(policy))
        for j, w in enumerate(check["preferences"]):
            first = f"{yes(check['learned_agrees'][j])} / {yes(check['true_agrees'][j])}"
            lines.append(f"| {name} | {w} | {' | '.join(bold(check['learned'][j]))} | "
                         f"{' | '.join(bold(check['true'][j]))} | {first} | {policy[j]} |")
        counts[name] = (sum(check["learned_agrees"]), sum(check["true_agrees"]))
    return "\n".join(lines), counts


def reward_checks(pattern: str, root=None) -> dict[str, dict]:
    """The ``reward_check`` blocks of the results files matching ``pattern`` (reward-check's), each named by
    its run, e.g. "MOIQ β = 0, seed 0, 300 k" (Chapter 6.4); empty where none has run."""
    algo = {"moiq": "MOIQ", "moiq_pa": "MOIQ-PA", "iq": "IQ-Learn"}
    checks = {}
    for run in maybe_runs(pattern, root) or []:
        config = run["provenance"]["config"]
        trained = config["run"]
        name = f"{algo[trained['algo']]} β = {trained['beta']:g}, seed {trained['seed']}, {config['step'] // 1000} k"
        checks[name] = run["results"]["reward_check"]
    return checks


def reward_spread(check: dict) -> float:
    """How far apart a reward check's preferences' rewards lie, in units of their size (Chapter 6.4): the
    consensus term Σ_j ‖r_own − r_j‖₂ over the n − 1 other preferences, over the mean ‖r_own‖₂."""
    return check["consensus"] / (len(check["preferences"]) - 1) / check["reward_norm"]


def reward_verdict(name: str, check: dict, row: int, experts: list[str]) -> str:
    """One sentence of a reward check on preference ``row`` (Chapter 6.4): how many preferences rank their own
    expert first; on this row, which expert's demonstrations come first under the learned reward, and the row's
    own expert's score; the run's own policy there; and how far apart the preferences' rewards lie, in units of
    their size (the consensus term over the n − 1 other preferences, over the mean ‖r_own‖)."""
    learned = np.asarray(check["learned"])
    first = int(np.argmax(learned[row]))
    spread = reward_spread(check)
    scores = ", ".join(f"{e} {v:.0f}" for e, v in zip(experts, learned[row]))
    said = f"{name}: {sum(check['learned_agrees'])} of {len(learned)} preferences rank their own expert first; "
    if first == row:
        said += f"this one does ({scores})"
    else:
        said += f"this one ranks the {experts[first]} expert first ({scores})"
    if "policy_learned" in check:
        said += f", and its own policy scores {check['policy_learned'][row]:.0f}"
    return said + f"; the preferences' rewards lie {spread:.1f} times their size apart"


def level_table(runs: dict[str, list[dict]], prefs: dict[str, list], setting: str = "",
                header: bool = True) -> tuple[str, dict[str, str]]:
    """MOIQ's held-out cells against :func:`moiq_level` on every task (Chapter 6.4), one row per rule of choosing
    the network: the periodic evaluations' (every run) and validation episodes' (the runs that recorded one).
    ``setting`` names a variant in the rule column ("validation, averaged actor"); ``header=False`` gives its
    rows alone, to follow another table's.

    Returns the Markdown and, per task, a verdict by the validation rule where a run has it, else the periodic."""
    rows = ["| task | rule | seeds | held-out, per preference | level | paper (Table 5) | below the level on |",
            "|---|---|---|---|---|---|---|"] if header else []
    verdicts = {}
    for task, task_runs in runs.items():
        level, paper = per_pref([moiq_level(task)]), ", ".join(map(str, PAPER_TABLE5[task]["MOIQ"]))
        for rule, values in (("periodic", normalized(task_runs, "periodic")), ("validation", selected(task_runs))):
            if values is None:
                continue
            low = below_level(values, task, prefs[task])
            label = f"{rule}, {setting}" if setting else rule
            rows.append(f"| {TITLE.get(task, task)} | {label} | {len(values)} | {per_pref(values)} | {level} | "
                        f"{paper} | {', '.join(low) or 'none'} |")
            seeds = f"{len(values)} seed{'s' if len(values) > 1 else ''}, {rule} rule"
            verdicts[task] = (f"reaches the level on every preference ({seeds})" if not low
                              else f"is below the level on {', '.join(low)} ({seeds})")
    return "\n".join(rows), verdicts


def _nmi(run: dict, protocol: str) -> float | None:
    """A run's NMI by one of Chapter 5's protocols, ``sampled`` or ``mean action`` (None: not recorded)."""
    block = run["results"]["disentanglement"]
    block = block.get("sampled", block) if protocol == "sampled" else block.get("mean action")
    return None if block is None else float(block["nmi"])


def pa_table(pa: dict[str, list[dict]], moiq: dict[str, list[dict] | None], prefs: dict[str, list],
             setting: str = "", header: bool = True) -> tuple[str, dict[str, str]]:
    """MOIQ-PA (low annotation) against fully labelled MOIQ of the same setting and seeds (Tables 1 and 2,
    Chapter 6.4): per task, both held-out returns per preference (networks chosen by validation episodes where
    every run has them), MOIQ's largest lead, and NMI under both of Chapter 5's protocols beside Table 1's.
    ``setting`` names a variant beside the task ("averaged actor"); ``header=False`` gives its rows alone.

    Returns the Markdown and, per task, a verdict: whether NMI reaches the paper's less 0.1 under each protocol
    and whether the return is within 0.1 of MOIQ's on every preference."""
    rows = ["| task | seeds | MOIQ-PA | MOIQ, same seeds | MOIQ's largest lead | NMI sampled / mean action "
            "| paper NMI |", "|---|---|---|---|---|---|---|"] if header else []
    verdicts = {}
    for task, runs in pa.items():
        seeds = {r["provenance"]["seed"] for r in runs}
        labelled = [r for r in moiq.get(task) or [] if r["provenance"]["seed"] in seeds]
        ours, paper_nmi = _validated(runs), PAPER_TABLE1[task][0]
        nmi = {p: [v for r in runs if (v := _nmi(r, p)) is not None] for p in ("sampled", "mean action")}
        reach = [p for p, v in nmi.items() if v and np.mean(v) >= paper_nmi - 0.1]
        said = (f"NMI reaches the paper's less 0.1 by {' and '.join(reach)}" if reach
                else "NMI is below the paper's less 0.1 by every protocol recorded")
        moiq_cell, lead_cell = "not run", "–"
        if labelled:
            theirs = _validated(labelled)
            lead = np.mean(theirs, axis=0) - np.mean(ours, axis=0)
            moiq_cell, lead_cell = per_pref(theirs), f"{lead.max():.2f}"
            behind = [str(w) for w, g in zip(prefs[task], lead) if g > 0.1]
            said += ("; the return is within 0.1 of MOIQ's on every preference" if not behind
                     else f"; the return is more than 0.1 below MOIQ's on {', '.join(behind)}")
        else:
            said += "; fully labelled MOIQ of these seeds has not run"
        nmi_cell = " / ".join(f"{np.mean(v):.2f}" if v else "not recorded" for v in nmi.values())
        name = f"{TITLE.get(task, task)}, {setting}" if setting else TITLE.get(task, task)
        rows.append(f"| {name} | {len(runs)} | {per_pref(ours)} | {moiq_cell} | {lead_cell} | "
                    f"{nmi_cell} | {paper_nmi} |")
        verdicts[task] = said
    return "\n".join(rows), verdicts


def _validated(runs: list[dict]) -> np.ndarray:
    """Held-out returns of the networks validation episodes chose where every run has one, else the periodic
    rule's for every run (one rule for all, never a mix)."""
    return selected(runs) if all("selection" in r["results"] for r in runs) else normalized(runs, "periodic")


def loss_table(runs: dict[str, dict | None], first: int = 5_000) -> str:
    """What a run's critic did (Chapter 6's diagnosis): per row, the IQ objective's value term at step ``first``
    and at the last logged update, and there the actor and critic losses (actor loss ≈ −Q, so it tracks the
    scale of the values), the χ² term c·E_μ[(ωᵀr)²] (the scale of the inferred rewards) and the consensus
    penalty Σ_j ‖r_own − r_j‖₂ before its β (how far the preferences' rewards are from agreeing).
    ``runs`` maps a row name to one results file with a ``losses`` log (None: not run)."""
    rows = ["| run | value term, first → last | actor loss, last | critic loss, last | χ², last | consensus, last |",
            "|---|---|---|---|---|---|"]
    for name, run in runs.items():
        if run is None:
            rows.append(f"| {name} | not run | – | – | – | – |")
            continue
        log = run["results"]["losses"]
        start = min(log, key=lambda entry: abs(entry[0] - first))[1]
        end = log[-1][1]
        rows.append(f"| {name} | {start['value_term']:.2f} → {end['value_term']:.2f} | {end['actor_loss']:.0f} | "
                    f"{end['critic_loss']:.0f} | {end['chi2']:.1f} | {end['consensus']:.1f} |")
    return "\n".join(rows)


def loss_curve(run: dict, key: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps and one term of a run's loss log (``"consensus"``, ``"chi2"``, ``"actor_loss"``, ...), every
    logged update (Chapter 6: what the critic did over a run)."""
    log = run["results"]["losses"]
    return np.array([step for step, _ in log]), np.array([entry[key] for _, entry in log], dtype=float)


def ablation_table(task: str, prefs, runs: dict[str, list[dict] | None]) -> str:
    """One row per change, held-out normalized return per preference (mean ± std over seeds) and its seeds.

    ``runs`` maps a change (the first is the baseline) to its results files; None: not run yet. Every row is
    the network the periodic evaluations chose (:func:`normalized`'s ``periodic``), so that a run whose network
    validation episodes chose is compared by the same rule as the others."""
    rows = [f"| {TITLE.get(task, task)}: change | seeds | " + " | ".join(str(w) for w in prefs) + " | mean |",
            "|---|---|" + "---|" * (len(prefs) + 1)]
    for change, files in runs.items():
        values = normalized(files, "periodic")
        if values is None:
            rows.append(f"| {change} | 0 | " + " | ".join("not run" for _ in prefs) + " | – |")
        else:
            rows.append(f"| {change} | {len(values)} | " + cells(values)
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


def kept_against_last(runs: list[dict]) -> dict:
    """Where a run's kept network comes from: each run's best step, whether it is the first periodic evaluation,
    and the mean over runs of the kept network's held-out cells beside the last evaluation's (Chapter 6.4).
    A ranking by the mean over preferences can keep an early network that does little, when learning one gait
    for every preference costs the others more than doing little does."""
    first = [run["results"]["best"]["step"] == run["results"]["history"][0]["step"] for run in runs]
    return {"steps": [run["results"]["best"]["step"] for run in runs], "first": first,
            "kept": np.mean([run["results"]["test"]["normalized_return"] for run in runs], axis=0),
            "last": np.mean([learning_curve(run)[1][-1] for run in runs], axis=0)}


def evaluation_swing(run: dict, after: int = 20_000, of_mean: bool = False) -> float:
    """How far one periodic evaluation's normalized return moves from the last, on average over preferences and
    the evaluations after step ``after``: mean |Δ| between checks (Chapter 6: falls against whole episodes).
    ``of_mean``: the move of the mean over preferences instead, the score that ranks a run's networks."""
    steps, values = learning_curve(run)
    later = values[steps > after]
    return float(np.abs(np.diff(later.mean(1) if of_mean else later, axis=0)).mean())


def periodic_mean(run: dict, after: int = 20_000) -> float:
    """The normalized return of the periodic evaluations after step ``after``, averaged over them and the
    preferences: how well a run plays over its training, not only at its best network (Chapter 6, A.7's MOIQ
    against IQ-Learn, whose Table 5 cells are each run's best)."""
    steps, values = learning_curve(run)
    return float(values[steps > after].mean())


def periodic_by_part(run: dict, parts: int = 3, per_preference: bool = False) -> np.ndarray:
    """The periodic evaluations' normalized return, averaged over preferences and the checks in each of
    ``parts`` equal spans of the run's steps (Chapter 6): whether a run still improves at the end of its budget,
    or plays no better in its last span than in the one before. ``per_preference=True`` keeps the preferences
    apart, shape (parts, preferences). Raises ``ValueError`` where a span holds no check: its mean would be a
    silent nan."""
    steps, values = learning_curve(run)
    if not per_preference:
        values = values.mean(axis=1)
    edges = np.linspace(0, steps.max(), parts + 1)
    spans = [values[(steps > lo) & (steps <= hi)] for lo, hi in zip(edges[:-1], edges[1:])]
    if any(len(span) == 0 for span in spans):
        raise ValueError(f"{len(steps)} periodic checks cannot fill {parts} spans of the run's steps")
    return np.array([span.mean(axis=0) for span in spans])


def averaged_actor_effect(plain: dict, averaged: dict) -> dict:
    """One training, two actors evaluated: a run and its ``--actor-average`` twin (Chapter 6). ``swing`` is each
    one's :func:`evaluation_swing`, ``cut`` the share of it the average removes, ``held_out`` each one's held-out
    returns per preference (the periodic rule's network). Raises ``ValueError`` if the loss logs differ: then the
    two runs did not train alike and the comparison means nothing."""
    if plain["results"]["losses"] != averaged["results"]["losses"]:
        raise ValueError("the two runs' loss logs differ: they are not one training evaluated twice")
    swing = [evaluation_swing(r) for r in (plain, averaged)]
    held_out = [normalized([r], "periodic")[0] for r in (plain, averaged)]
    return {"swing": swing, "cut": 1 - swing[1] / swing[0], "held_out": held_out}


def rescoring_gap(runs: list[dict]) -> float | None:
    """Mean |periodic − validation| over the shortlisted networks of runs chosen by validation episodes: how much
    one network's score changes when it is played again (Chapter 6); None where no run recorded a selection."""
    gaps = [abs(c["periodic"] - c["validation"]) for r in runs for c in r["results"].get("selection", {}).get(
        "candidates", [])]
    return float(np.mean(gaps)) if gaps else None


def mean_curve(runs: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Steps and the normalized return averaged over preferences and seeds (the shortest run's steps)."""
    curves = [learning_curve(r) for r in runs]
    k = min(len(steps) for steps, _ in curves)
    return curves[0][0][:k], np.mean([values[:k].mean(1) for _, values in curves], axis=0)
