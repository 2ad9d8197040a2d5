"""Continuous Deep Sea Treasure (paper §5.1 and Appendix A.2), taught in Chapter 4.

The paper says only that the state is a 2-D continuous box ``[0, 11]²``, the action is 2-D
continuous, the reward is ``(treasure value, step cost)`` with Yang et al. (2019)'s values and a
step cost of −1. Everything else is our choice, made so that the continuous world keeps the
discrete world's Pareto front exactly:

* **Observation** ``(x, y)``: ``x`` is the horizontal position (the discrete column), ``y`` the
  depth (the discrete row), both in ``[0, 11]``. A position lies in cell ``(floor(y), floor(x))``
  of the 11 × 11 map of :func:`moirl_lite.envs.sea_map`.
* **Start** at ``(0.5, 0.5)``, the centre of the discrete start cell. A treasure cell
  ``(row, col)`` is then ``(row − ½) + (col − ½)`` away in L1 (½ for the nearest), so a policy
  whose steps are a little shorter than 1 (a tanh-squashed actor's always are) needs
  ``row + col`` steps, the discrete number.
  ``reset(options={"random_start": True})`` instead starts uniformly in open water (exploring
  starts, used only to train the SAC experts; demonstrations and evaluation use the fixed start).
* **Action** ``a ∈ [-1, 1]²`` is a displacement ``(dx, dy)`` rescaled onto the L1 unit ball,
  ``a / max(1, |dx| + |dy|)``. An L1 step of at most 1 is what a grid move is; a Euclidean or
  box step would let a diagonal move cover two cells at once and move the front.
* **Walls**: positions are clipped to ``[0, 11)``. A move whose end point lies in the seabed
  (the cells below each treasure) is refused and the submarine stays where it was, as in the
  discrete world. Only the end point is checked: a move may clip a corner of the seabed.
* **Treasure**: ending a move inside a treasure cell pays its value and terminates the episode.
* **Reward** ``[treasure, −1]`` every step, returned as a vector (MO-Gymnasium's convention, with
  ``reward_space``) and repeated in ``info["vector_reward"]``. Registered as
  ``moirl_lite/ContinuousDST-v0`` with a 100-step limit (truncation), like the discrete world.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .dst import GRID_SIZE, SEABED, TIME_LIMIT, TREASURE_CELLS, sea_map

ENV_ID = "moirl_lite/ContinuousDST-v0"
START = np.array([0.5, 0.5], dtype=np.float32)
_UPPER = np.float32(GRID_SIZE) - np.float32(1e-4)  # positions stay inside the last cell


class ContinuousDST(gym.Env):
    """Deep Sea Treasure with continuous position and continuous moves (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium convention)

    def __init__(self, map_name: str = "convex", render_mode: str | None = None):
        self.map_name = map_name
        self.grid = sea_map(map_name)
        self.observation_space = spaces.Box(0.0, float(GRID_SIZE), shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.reward_space = spaces.Box(
            np.array([0.0, -1.0], dtype=np.float32),
            np.array([float(self.grid.max()), -1.0], dtype=np.float32),
            dtype=np.float32,
        )
        self.reward_dim = 2
        self.render_mode = render_mode
        self._pos = START.copy()
        self._water = np.argwhere(self.grid == 0.0)  # (row, col) of open-water cells

    def cell(self, pos=None) -> tuple[int, int]:
        """The map cell ``(row, col)`` holding position ``pos = (x, y)`` (default: the current one)."""
        x, y = self._pos if pos is None else pos
        return int(np.floor(y)), int(np.floor(x))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and options.get("random_start"):
            row, col = self._water[self.np_random.integers(len(self._water))]
            self._pos = (np.array([col, row]) + self.np_random.uniform(0.0, 1.0, 2)).astype(np.float32)
        else:
            self._pos = START.copy()
        return self._pos.copy(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)
        move = a / max(1.0, float(np.abs(a).sum()))
        new = np.clip(self._pos + move, 0.0, _UPPER).astype(np.float32)
        value = self.grid[self.cell(new)]
        if value != SEABED:
            self._pos = new
        treasure = float(self.grid[self.cell()]) if value > 0 else 0.0
        reward = np.array([treasure, -1.0], dtype=np.float32)
        return self._pos.copy(), reward, treasure > 0, False, {"vector_reward": reward.copy()}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        scale = 20
        img = np.full((GRID_SIZE * scale, GRID_SIZE * scale, 3), (40, 90, 160), dtype=np.uint8)
        for (row, col) in TREASURE_CELLS:
            img[row * scale : (row + 1) * scale, col * scale : (col + 1) * scale] = (230, 190, 40)
            img[(row + 1) * scale :, col * scale : (col + 1) * scale] = (90, 60, 30)
        x, y = (self._pos * scale).astype(int)
        img[max(0, y - 3) : y + 3, max(0, x - 3) : x + 3] = (250, 250, 250)
        return img


def treasure_cell_of(value: float, map_name: str = "convex") -> tuple[int, int]:
    """The cell ``(row, col)`` of the treasure worth ``value``; ``ValueError`` if there is none."""
    grid = sea_map(map_name)
    hits = np.argwhere(np.isclose(grid, value))
    if len(hits) != 1 or value <= 0:
        raise ValueError(f"No treasure worth {value} on the {map_name} map.")
    return int(hits[0][0]), int(hits[0][1])


def register_envs() -> None:
    """Register ``moirl_lite/ContinuousDST-v0`` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point=ContinuousDST, max_episode_steps=TIME_LIMIT)
