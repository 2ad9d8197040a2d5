"""Behaviour cloning conditioned on ω: regress the actor's deterministic action on the experts' actions.

The simplest baseline of Chapter 4: min E_(s,a,ω)~demos ‖tanh(μ(s,ω)) − a‖². It never sees the
environment and never infers a reward.
"""

from __future__ import annotations

import torch

from ..nets import Actor
from ..optim import Adam
from .buffer import Batch


class BC:
    """An :class:`~moirl_lite.nets.Actor` fitted to demonstrations by mean squared error."""

    def __init__(self, obs_dim: int, act_dim: int, preferences, hidden=(256, 256), lr: float = 1e-3,
                 obs_low=None, obs_high=None):
        self.preferences = torch.as_tensor(preferences, dtype=torch.float32)
        self.actor = Actor(obs_dim, act_dim, self.preferences.shape[1], hidden, obs_low, obs_high)
        self.actor_opt = Adam(self.actor.parameters(), lr=lr)

    def update(self, expert: Batch, policy: Batch | None = None) -> dict[str, float]:
        pred = self.actor.mode(expert.obs, self.preferences[expert.pref])
        loss = ((pred - expert.act) ** 2).sum(-1).mean()
        self.actor_opt.zero_grad()
        loss.backward()
        self.actor_opt.step()
        return {"bc_loss": loss.item()}

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "actor_opt": self.actor_opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.actor_opt.load_state_dict(state["actor_opt"])
