"""Soft actor-critic conditioned on a preference ω (Haarnoja et al. 2018), with a vector critic.

The critic learns Q(s,a,ω) ∈ ℝᵈ by the vector soft Bellman backup
``y = r + γ(1 − done)(Q̄(s′,a′,ω) − α log π(a′|s′,ω)·1)``; the actor minimizes
``α log π(a|s,ω) − ωᵀQ(s,a,ω)``. Since ω sums to one, ωᵀ of the backup is the ordinary scalar
SAC backup of the reward ωᵀr. Used to train the paper's experts (one per preference, A.7).
``scalar_critic=True`` learns ωᵀQ alone from ωᵀr, the single-objective SAC of the paper's experts
(A.7: IQ-Learn's and CleanRL's code): the vector critic spends its squared error on every component,
whatever weight ω gives it (Chapter 6.2 measures what that costs on Mo-Ant). Taught in Chapter 4.
"""

from __future__ import annotations

import copy

import torch

from ..nets import Actor, VectorCritic, frozen, soft_update
from ..optim import Adam
from .buffer import Batch


class SAC:
    """Preference-conditioned SAC with twin vector critics and (by default) a learned temperature."""

    def __init__(self, obs_dim: int, act_dim: int, preferences, hidden=(256, 256), lr: float = 3e-4,
                 gamma: float = 0.99, tau: float = 0.005, alpha: float = 0.2, learn_alpha: bool = True,
                 obs_low=None, obs_high=None, scalar_critic: bool = False):
        self.preferences = torch.as_tensor(preferences, dtype=torch.float32)
        d = self.preferences.shape[1]
        self.scalar_critic = scalar_critic
        self.actor = Actor(obs_dim, act_dim, d, hidden, obs_low, obs_high)
        self.critic = VectorCritic(obs_dim, act_dim, d, 1 if scalar_critic else d, hidden, heads=2,
                                   obs_low=obs_low, obs_high=obs_high)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self._critic_params, self._target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        self.log_alpha = torch.tensor(float(alpha)).log().requires_grad_(learn_alpha)
        self.learn_alpha = learn_alpha
        self.target_entropy = -float(act_dim)
        self.gamma, self.tau = gamma, tau
        self.actor_opt = Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = Adam(self.critic.parameters(), lr=lr)
        self.alpha_opt = Adam([self.log_alpha], lr=lr)

    def scalarize(self, q: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        """ωᵀQ of the critic's output (..., B, d), or its one component when the critic is scalar."""
        return q[..., 0] if self.scalar_critic else (q * w).sum(-1)

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def update(self, batch: Batch, terminal_value: torch.Tensor | None = None) -> dict[str, float]:
        """One step of the critic, the actor and the temperature. ``terminal_value`` (shape (d,)) is what a
        terminal row bootstraps from instead of 0: the absorbing state's value (GAIL's, agents.gail_sac)."""
        w = self.preferences[batch.pref]
        alpha = self.log_alpha.exp().detach()
        reward = (batch.reward * w).sum(-1, keepdim=True) if self.scalar_critic else batch.reward
        with torch.no_grad():
            a2, logp2 = self.actor.sample(batch.next_obs, w)
            q2 = self.critic_target(batch.next_obs, a2, w)  # (2, B, d)
            scalar = self.scalarize(q2, w)[..., None]
            q2 = torch.where(scalar[0] <= scalar[1], q2[0], q2[1])  # the head with the smaller ωᵀQ, per row
            y = reward + self.gamma * (1 - batch.done)[:, None] * (q2 - alpha * logp2[:, None])
            if terminal_value is not None:
                y = y + self.gamma * batch.done[:, None] * terminal_value
        critic_loss = ((self.critic(batch.obs, batch.act, w) - y) ** 2).sum(-1).mean()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()

        a, logp = self.actor.sample(batch.obs, w)
        with frozen(self._critic_params):  # the actor step moves π only
            q = self.scalarize(self.critic(batch.obs, a, w), w).min(0).values
        actor_loss = (alpha * logp - q).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()

        if self.learn_alpha:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad()
            alpha_loss.backward()
            self.alpha_opt.step()
        soft_update(self._target_params, self._critic_params, self.tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "alpha": self.alpha}

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
