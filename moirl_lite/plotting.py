"""One house style for every figure, Deep Sea Treasure drawings and objective-space plots.

Used from Chapter 1 on.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from .preferences import sweep_edges

FIGSIZE = (6.4, 4.0)
PALETTE = ("#1b6ca8", "#d1495b", "#2e933c", "#edae49", "#6a4c93", "#00798c", "#7f7f7f")

HOUSE_STYLE = {
    "figure.figsize": FIGSIZE,
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.prop_cycle": plt.cycler(color=PALETTE),
}


def use_house_style() -> None:
    """Apply the book's matplotlib style (fixed figure size, readable fonts, one palette)."""
    plt.rcParams.update(HOUSE_STYLE)


def _axes(ax, figsize=FIGSIZE):
    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def draw_dst(
    dst,
    trajectories: Sequence[Sequence[int]] = (),
    labels: Sequence[str] | None = None,
    ax=None,
    title: str | None = None,
    values=None,
    value_label: str = "",
):
    """Draw a Deep Sea Treasure map (water, seabed, treasures with their values) and state paths.

    ``dst`` is a :class:`moirl_lite.envs.DeepSeaTreasure`; each trajectory is a sequence of state
    indices, drawn through cell centres with its start and end marked. ``values`` (one number per
    state, e.g. an occupancy measure) shades the cells instead of the plain water colour.
    """
    ax = _axes(ax, figsize=(5.2, 5.2))
    grid = dst.grid
    kind = np.where(grid < 0, 0, np.where(grid > 0, 2, 1))  # seabed, water, treasure
    ax.imshow(kind, cmap=ListedColormap(["#5b4636", "#cfe8f7", "#f6d55c"]), vmin=0, vmax=2)
    if values is not None:
        shade = np.full(grid.shape, np.nan)
        shade[dst.cells[:, 0], dst.cells[:, 1]] = np.asarray(values, dtype=float)
        image = ax.imshow(shade, cmap="viridis", alpha=0.85)
        ax.figure.colorbar(image, ax=ax, shrink=0.8, label=value_label)
    for (row, col), value in zip(np.argwhere(grid > 0), grid[grid > 0]):
        ax.text(col, row, f"{value:g}", ha="center", va="center", fontsize=8, fontweight="bold")
    ax.set_xticks(range(grid.shape[1]))
    ax.set_yticks(range(grid.shape[0]))
    ax.set_xticks(np.arange(-0.5, grid.shape[1]), minor=True)
    ax.set_yticks(np.arange(-0.5, grid.shape[0]), minor=True)
    ax.grid(which="minor", color="white", linewidth=0.8)
    ax.grid(which="major", visible=False)
    ax.tick_params(which="both", length=0, labelsize=8)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.text(0, 0, "S", ha="center", va="center", fontsize=9, color="black")
    labels = list(labels) if labels is not None else [None] * len(trajectories)
    for k, (path, label) in enumerate(zip(trajectories, labels)):
        cells = np.array([dst.cell(int(s)) for s in path], dtype=float)
        jitter = 0.12 * (k - (len(trajectories) - 1) / 2)
        ax.plot(cells[:, 1] + jitter, cells[:, 0] + jitter, "-", lw=2.2, color=PALETTE[k % len(PALETTE)], label=label)
        ax.plot(cells[-1, 1] + jitter, cells[-1, 0] + jitter, "o", ms=7, color=PALETTE[k % len(PALETTE)])
    if any(label is not None for label in labels):
        ax.legend(loc="upper right", framealpha=0.9)
    if title:
        ax.set_title(title)
    return ax


def plot_front(
    points,
    ax=None,
    label: str | None = None,
    ref=None,
    objective_names: Sequence[str] = ("objective 1", "objective 2"),
    color=None,
    marker: str = "o",
    annotate: Sequence[str] | None = None,
):
    """Scatter two-objective points, joined as a staircase front; shade the region they dominate
    above ``ref`` (the hypervolume) when ``ref`` is given."""
    ax = _axes(ax)
    P = np.asarray(points, dtype=float)
    P = P[np.argsort(P[:, 0])]
    (line,) = ax.plot(P[:, 0], P[:, 1], marker, color=color, label=label, ms=6, zorder=3)
    if ref is not None:
        ref = np.asarray(ref, dtype=float)
        xs = np.concatenate([[ref[0]], P[:, 0]])
        # staircase: to the right of each point the front is at least that point's second objective
        best = np.maximum.accumulate(P[::-1, 1])[::-1]
        for x0, x1, y in zip(xs[:-1], xs[1:], best):
            ax.fill_between([x0, x1], ref[1], y, color=line.get_color(), alpha=0.12, lw=0)
    if annotate is not None:
        for (x, y), text in zip(np.asarray(points, dtype=float), annotate):
            ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel(objective_names[0])
    ax.set_ylabel(objective_names[1])
    if label:
        ax.legend()
    return ax


def plot_projections(points, prefs, axes=None, objective_names: Sequence[str] | None = None, label: str | None = None,
                     **plot_kwargs):
    """Figure 10's view of a three-objective transfer sweep: one panel per edge of the sweep
    (:func:`moirl_lite.preferences.sweep_edges`), plotting the returns of the two objectives whose weights move.

    ``points`` holds one return vector per preference of ``prefs``. Returns the axes. Taught in Chapter 6.
    """
    P, n = np.asarray(points, dtype=float), len(np.asarray(prefs))
    if P.shape[0] != n:
        raise ValueError(f"{P.shape[0]} return vectors for {n} preferences.")
    edges = sweep_edges(prefs)
    if axes is None:
        _, axes = plt.subplots(1, len(edges), figsize=(4.2 * len(edges), 3.6))
    axes = np.atleast_1d(axes)
    names = objective_names or [f"objective {k + 1}" for k in range(P.shape[1])]
    for ax, (rows, (i, j)) in zip(axes, edges):
        ax.plot(P[rows, i], P[rows, j], "o-", ms=4, label=label, **plot_kwargs)
        ax.set(xlabel=f"{names[i]} return", ylabel=f"{names[j]} return")
    return axes


def draw_policy(dst, policy, ax=None, color: str = "#222222", min_prob: float = 0.05, states=None):
    """Arrows of a policy on a Deep Sea Treasure map (draw the map first with :func:`draw_dst`).

    Each action with probability ≥ ``min_prob`` gets an arrow from the cell centre, its length
    proportional to the probability; ``states`` limits the drawing to some states. Chapter 2.
    """
    ax = _axes(ax, figsize=(5.2, 5.2))
    deltas = {0: (0, -1), 1: (0, 1), 2: (-1, 0), 3: (1, 0)}  # (dx, dy) on screen for up, down, left, right
    chosen = range(dst.mdp.n_states) if states is None else states
    for s in chosen:
        if dst.mdp.terminal[s]:
            continue
        row, col = dst.cell(int(s))
        for a, (dx, dy) in deltas.items():
            p = float(policy[s, a])
            if p >= min_prob:
                ax.arrow(col, row, 0.42 * p * dx, 0.42 * p * dy, head_width=0.12, length_includes_head=True,
                         color=color, lw=1.0)
    return ax


def draw_continuous_dst(paths=(), labels: Sequence[str] | None = None, ax=None, title: str | None = None,
                        colors: Sequence[str] | None = None, alpha: float = 1.0, lw: float = 2.0):
    """The Deep Sea Treasure map with continuous paths ``(x, y)`` (Chapter 4) drawn on it.

    Position ``(x, y)`` lies in cell ``(floor(y), floor(x))``; the map is the discrete one of
    :func:`draw_dst`, whose cell ``(row, col)`` is centred at ``(col, row)`` in the picture.
    """
    from .envs import make_dst

    ax = draw_dst(make_dst("convex"), ax=ax, title=title)
    labels = list(labels) if labels is not None else [None] * len(paths)
    colors = list(colors) if colors is not None else [PALETTE[k % len(PALETTE)] for k in range(len(paths))]
    for path, label, color in zip(paths, labels, colors):
        p = np.asarray(path, dtype=float) - 0.5
        ax.plot(p[:, 0], p[:, 1], "-", lw=lw, color=color, label=label, alpha=alpha)
        ax.plot(p[-1, 0], p[-1, 1], "o", ms=6, color=color, alpha=alpha)
    if any(label is not None for label in labels):
        ax.legend(loc="upper right", framealpha=0.9)
    return ax


def save_gif(frames, path, fps: int = 15) -> None:
    """Write ``frames`` (n, h, w, 3) uint8 as a looping GIF (imageio, installed with MO-Gymnasium's MuJoCo extra)."""
    import imageio.v2 as imageio

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, list(np.asarray(frames, dtype=np.uint8)), duration=1 / fps, loop=0)


def frame_strip(rows: dict, n: int = 6, ax_width: float = 1.6):
    """A grid of frames, one row per label: ``{"ω = [0.9, 0.1]": frames, ...}``, ``n`` frames
    evenly spaced through each episode (a printable stand-in for a GIF). Returns the figure."""
    fig, axes = plt.subplots(len(rows), n, figsize=(ax_width * n, ax_width * 0.75 * len(rows) + 0.3),
                             squeeze=False)
    for r, (label, frames) in enumerate(rows.items()):
        picks = np.linspace(0, len(frames) - 1, n).round().astype(int)
        for c, k in enumerate(picks):
            ax = axes[r, c]
            ax.imshow(frames[k])
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.tight_layout()
    return fig
