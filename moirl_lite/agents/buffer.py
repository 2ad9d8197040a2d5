"""Transitions with vector rewards and preference labels, stored as preallocated tensors (Chapter 4)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch


@dataclass
class Batch:
    """Rows of transitions: ``reward`` is the vector reward (B, d); ``pref`` indexes the training preferences."""

    obs: torch.Tensor
    act: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    done: torch.Tensor  # 1.0 where the episode terminated (not truncated): no bootstrap from s′
    pref: torch.Tensor  # long

    def __len__(self) -> int:
        return self.obs.shape[0]

    @staticmethod
    def cat(*batches: Batch) -> Batch:
        return Batch(**{f.name: torch.cat([getattr(b, f.name) for b in batches]) for f in fields(Batch)})


def preference_rows(pref: torch.Tensor, n_prefs: int) -> list[torch.Tensor]:
    """The row indices of each preference 0..n−1, ascending (``torch.nonzero(pref == j)``)."""
    return [torch.nonzero(pref == j).flatten() for j in range(n_prefs)]


class ReplayBuffer:
    """A ring buffer of transitions; ``sample`` draws uniformly with a torch generator (reproducible).

    Until it wraps, the buffer also keeps each preference's row indices as rows arrive, so that
    :meth:`preference_rows` costs nothing instead of a scan of every row per training step.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, reward_dim: int):
        self.capacity = capacity
        self.data = {
            "obs": torch.zeros(capacity, obs_dim),
            "act": torch.zeros(capacity, act_dim),
            "reward": torch.zeros(capacity, reward_dim),
            "next_obs": torch.zeros(capacity, obs_dim),
            "done": torch.zeros(capacity),
            "pref": torch.zeros(capacity, dtype=torch.long),
        }
        self.size = 0
        self.pos = 0
        self._rows: dict[int, torch.Tensor] | None = {}  # preference -> its row indices (first _count[j] valid)
        self._count: dict[int, int] = {}

    def add(self, obs, act, reward, next_obs, done: bool, pref: int) -> None:
        if self._rows is not None and self.pos == self.size:  # appending keeps every row list ascending
            self._append_row(int(pref), self.pos)
        else:  # overwriting an old row: the lists are rebuilt when asked for
            self._rows = None
        for key, value in (("obs", obs), ("act", act), ("reward", reward), ("next_obs", next_obs)):
            self.data[key][self.pos].copy_(torch.from_numpy(np.asarray(value)))  # a copy that casts, no new tensor
        self.data["done"][self.pos] = float(done)
        self.data["pref"][self.pos] = int(pref)
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> Batch:
        if self.size == 0:
            raise ValueError("Cannot sample from an empty replay buffer.")
        idx = torch.randint(self.size, (batch_size,), generator=generator)
        return Batch(**{k: torch.index_select(v, 0, idx) for k, v in self.data.items()})  # half of v[idx]'s cost

    def _append_row(self, pref: int, row: int) -> None:
        if pref not in self._rows:
            self._rows[pref], self._count[pref] = torch.empty(self.capacity, dtype=torch.long), 0
        self._rows[pref][self._count[pref]] = row
        self._count[pref] += 1

    def preference_rows(self, n_prefs: int) -> list[torch.Tensor]:
        """:func:`preference_rows` of the stored rows (views of the kept lists while the buffer has not wrapped)."""
        if self._rows is None:
            rows = preference_rows(self.data["pref"][: self.size], n_prefs)
            if self.pos == self.size:  # not wrapped (e.g. just loaded): keep them and extend them from here
                self._rows, self._count = {}, {}
                for j, r in enumerate(rows):
                    self._rows[j], self._count[j] = torch.empty(self.capacity, dtype=torch.long), len(r)
                    self._rows[j][: len(r)] = r
            return rows
        empty = torch.empty(0, dtype=torch.long)
        return [self._rows[j][: self._count[j]] if j in self._rows else empty for j in range(n_prefs)]

    def contents(self) -> Batch:
        """Every stored transition as one :class:`Batch` (views, not copies)."""
        return Batch(**{k: v[: self.size] for k, v in self.data.items()})

    def state_dict(self) -> dict:
        return {"data": {k: v[: self.size].clone() for k, v in self.data.items()}, "size": self.size, "pos": self.pos}

    def load_state_dict(self, state: dict) -> None:
        for k, v in state["data"].items():
            self.data[k][: len(v)] = v
        self.size, self.pos = int(state["size"]), int(state["pos"])
        self._rows = None  # rebuilt from the loaded rows when first asked for
