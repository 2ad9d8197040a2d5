"""Deep Sea Treasure as an exact :class:`~moirl_lite.tabular.TabularMOMDP` (paper Figure 1a).

An 11 × 11 grid; the submarine starts at (row, col) = (0, 0) and moves up, down, left or right.
A move into the seabed or off the grid leaves it where it is. Every step costs −1; entering a
treasure cell pays the treasure's value and ends the episode. The vector reward is
``[treasure, time]``, as MO-Gymnasium's ``deep-sea-treasure-v0`` returns it, and episodes are cut
at 100 steps. The convex map is Yang et al. (2019)'s, the one the paper uses; the concave map is
Vamplew et al. (2018)'s. Taught in Chapter 1 ("Multi-objective MDPs").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..tabular import TabularMOMDP, rollout, solve_scalarized

GRID_SIZE = 11
TIME_LIMIT = 100
SEABED = -10.0
ACTION_NAMES = ("up", "down", "left", "right")
ACTION_DELTAS = np.array([[-1, 0], [1, 0], [0, -1], [0, 1]])
OBJECTIVES = ("treasure", "time")

TREASURE_CELLS = ((1, 0), (2, 1), (3, 2), (4, 3), (4, 4), (4, 5), (7, 6), (7, 7), (9, 8), (10, 9))
TREASURE_VALUES = {
    "convex": (0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7),
    "concave": (1.0, 2.0, 3.0, 5.0, 8.0, 16.0, 24.0, 50.0, 74.0, 124.0),
}
GYM_IDS = {"convex": "deep-sea-treasure-v0", "concave": "deep-sea-treasure-concave-v0"}


def sea_map(map_name: str = "convex") -> np.ndarray:
    """The 11 × 11 map: treasure values, 0 for open water, −10 for the seabed below each treasure."""
    if map_name not in TREASURE_VALUES:
        raise ValueError(f"Unknown Deep Sea Treasure map {map_name!r}; choose from {sorted(TREASURE_VALUES)}.")
    grid = np.zeros((GRID_SIZE, GRID_SIZE))
    for (row, col), value in zip(TREASURE_CELLS, TREASURE_VALUES[map_name]):
        grid[row, col] = value
        grid[row + 1 :, col] = SEABED
    return grid


@dataclass(frozen=True)
class DeepSeaTreasure:
    """The tabular DST: its :class:`TabularMOMDP` plus the map and the state ↔ (row, col) mapping."""

    map_name: str
    mdp: TabularMOMDP
    grid: np.ndarray
    cells: np.ndarray  # cells[s] = (row, col)
    index: np.ndarray  # index[row, col] = s, or -1 for the seabed

    def state(self, row: int, col: int) -> int:
        """State index of cell (row, col); ``ValueError`` for the seabed or off the grid."""
        if not (0 <= row < GRID_SIZE and 0 <= col < GRID_SIZE) or self.index[row, col] < 0:
            raise ValueError(f"Cell ({row}, {col}) is not a state of Deep Sea Treasure.")
        return int(self.index[row, col])

    def cell(self, s: int) -> tuple[int, int]:
        row, col = self.cells[s]
        return int(row), int(col)

    @property
    def start(self) -> int:
        return self.state(0, 0)

    @property
    def treasure_states(self) -> np.ndarray:
        return np.array([self.state(r, c) for r, c in TREASURE_CELLS])

    @property
    def treasure_values(self) -> np.ndarray:
        return np.array(TREASURE_VALUES[self.map_name])

    def treasure(self, s: int) -> float:
        """The treasure value at state s (0 for open water)."""
        row, col = self.cell(s)
        return float(self.grid[row, col])

    @property
    def gym_id(self) -> str:
        return GYM_IDS[self.map_name]


def make_dst(map_name: str = "convex", gamma: float = 0.99) -> DeepSeaTreasure:
    """Build Deep Sea Treasure as a :class:`TabularMOMDP` with vector reward ``[treasure, time]``.

    Treasure cells are terminal (absorbing, zero reward). ``gamma`` may be 1 for undiscounted
    planning (:func:`moirl_lite.tabular.pareto_front`); exact evaluation needs ``gamma < 1``.
    """
    grid = sea_map(map_name)
    cells = np.argwhere(grid != SEABED)  # row-major order
    index = -np.ones((GRID_SIZE, GRID_SIZE), dtype=int)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    S, A = len(cells), len(ACTION_NAMES)
    P = np.zeros((S, A, S))
    R = np.zeros((S, A, 2))
    terminal = np.array([grid[r, c] > 0 for r, c in cells])
    for s, (row, col) in enumerate(cells):
        for a, (dr, dc) in enumerate(ACTION_DELTAS):
            if terminal[s]:
                P[s, a, s] = 1.0
                continue
            r2, c2 = row + dr, col + dc
            if not (0 <= r2 < GRID_SIZE and 0 <= c2 < GRID_SIZE) or grid[r2, c2] == SEABED:
                r2, c2 = row, col
            s2 = index[r2, c2]
            P[s, a, s2] = 1.0
            R[s, a] = (max(grid[r2, c2], 0.0), -1.0)
    p0 = np.zeros(S)
    p0[index[0, 0]] = 1.0
    mdp = TabularMOMDP(P=P, R=R, p0=p0, gamma=gamma, terminal=terminal, name=f"dst-{map_name}")
    return DeepSeaTreasure(map_name=map_name, mdp=mdp, grid=grid, cells=cells, index=index)


def target_treasure(dst: DeepSeaTreasure, omega) -> tuple[int, int]:
    """The cell of the treasure that the scalarized optimum for ω reaches under ``dst.mdp.gamma``.

    Value iteration over the 100-step limit (Eq. 1 reward), then one rollout of the greedy policy. Chapter 1.
    """
    policy = solve_scalarized(dst.mdp, omega, horizon=TIME_LIMIT).policy
    path = rollout(dst.mdp, policy, horizon=TIME_LIMIT, start=dst.start)
    if not path.terminated:
        raise ValueError(f"The optimum for preference {list(omega)} never reaches a treasure.")
    return dst.cell(int(path.states[-1]))


def expert_policy(dst: DeepSeaTreasure, target: tuple[int, int], other_treasures_are_border: bool = True) -> np.ndarray:
    """The paper's stochastic DST expert (Appendix A.7) aiming at the treasure in cell ``target``.

    From a cell it moves right with probability ∝ min(d_x^b, d_x^T) and down ∝ min(d_y^b, d_y^T), where
    d^T counts the cells still to go to the target along that axis and d^b the free cells before the
    "border" along that axis. The border is the grid's edge, the seabed **and every treasure other than
    the target**: with only the seabed as border the expert can step onto a nearer treasure on its way and
    end its episode there. States the expert never visits (left of, below or past the target) get the
    uniform policy. Chapter 3 ("Reward consensus on Deep Sea Treasure").
    """
    tr, tc = target
    if (tr, tc) not in TREASURE_CELLS:
        raise ValueError(f"Cell {target} holds no treasure.")
    blocked = dst.grid != 0 if other_treasures_are_border else dst.grid == SEABED
    blocked[tr, tc] = False

    def free_run(row: int, col: int, dr: int, dc: int) -> int:
        n = 0
        row, col = row + dr, col + dc
        while row < GRID_SIZE and col < GRID_SIZE and not blocked[row, col]:
            n, row, col = n + 1, row + dr, col + dc
        return n

    down, right = ACTION_NAMES.index("down"), ACTION_NAMES.index("right")
    pi = np.full((dst.mdp.n_states, len(ACTION_NAMES)), 1.0 / len(ACTION_NAMES))
    for s, (row, col) in enumerate(dst.cells):
        weight_right = min(free_run(row, col, 0, 1), max(tc - col, 0))
        weight_down = min(free_run(row, col, 1, 0), max(tr - row, 0))
        if weight_right + weight_down > 0 and not dst.mdp.terminal[s]:
            pi[s] = 0.0
            pi[s, right] = weight_right / (weight_right + weight_down)
            pi[s, down] = weight_down / (weight_right + weight_down)
    return pi
