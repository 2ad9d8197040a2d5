"""IQ-Learn (Garg et al. 2021) and MOIQ (paper Eq. 6, 8, 9; Algorithm 1), one implementation for both.

MOIQ learns a vector critic Q(s,a,ω) ∈ ℝᵈ for n training preferences at once. On a batch of
expert rows and policy rows, each labelled with the preference that produced it, it reads off
every preference's vector reward with the inverse soft Bellman operator,

    r_j(s,a) = (T^π Q_j)(s,a) = Q(s,a,ω_j) − γ(1 − done) V̄(s′,ω_j),   V(s,ω) = Q(s,ã,ω) − α log π(ã|s,ω)·1,

and minimizes the negative of Eq. 8 (all rows annotated):

    − E_expert[ωᵀr]  +  E_μ[ωᵀ(V(s) − γV̄(s′))]  +  c·E_μ[(ωᵀr)²]  +  β·E_μ[Σ_j ‖r_own − r_j‖₂],

where "own" is the row's preference, c = 1/(4·reg_alpha) is the χ² regularizer ψ applied to the
scalarized reward ωᵀr (the paper's weighted regularizer, A.7; ``regularizer="vector"`` applies it to
every component of r instead, c·‖r‖², A.7's choice for most robots), and μ mixes expert and policy
rows. The actor minimizes Eq. 9, E_μ[α log π(ã|s,ω) − ωᵀQ(s,ã,ω)].

With one preference and β = 0 every term depends on Q only through the scalar ωᵀQ(s,a,ω), so
this is exactly IQ-Learn's online loss (χ² on all rows, the ``value`` or ``v0`` variant, target
critic for V(s′)) for the scalar critic ωᵀQ — the "IQ" baseline of Table 5.
Every preference is evaluated in one forward pass of n·B rows.

``absorbing=True`` treats termination as DAC does (Kostrikov et al. 2019): an episode that
terminates enters an absorbing state s_abs and stays there, so a terminal row bootstraps from
V(s_abs, ω) instead of 0, and each terminal row in a batch brings one s_abs → s_abs row (one per
episode, as DAC stores it) whose reward r(s_abs) = (1 − γ)·Q(s_abs, ω) is learned like any other.
Without it, T^π Q fixes the value after termination at 0, which hands the learner a free choice
of the sign of "ending now" (termination bias); with it, ending early costs what the experts'
occupancy says it should. Taught in Chapter 4.
"""

from __future__ import annotations

import copy

import torch

from ..nets import Actor, VectorCritic, frozen, soft_update
from ..optim import Adam
from ..train_config import CONSENSUS_GRAD, REGULARIZERS
from .buffer import Batch


def inverse_soft_bellman(q: torch.Tensor, v_next: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    """Vector reward r = Q(s,a) − γ(1 − done)·V(s′) (paper Eq. 3 on a batch), any leading shape.

    ``q`` and ``v_next`` are shaped (..., B, d) and ``done`` (B,). Taught in Chapter 4 (exercise 4.1).
    """
    return q - gamma * (1.0 - done)[:, None] * v_next


def consensus_penalty(rewards: torch.Tensor, own: torch.Tensor, grad: str = "all") -> torch.Tensor:
    """Mean over rows of Σ_j ‖r_own − r_j‖₂ (the β term of Eq. 6/8).

    ``rewards`` is shaped (n, B, d): every training preference's vector reward on the same rows;
    ``own`` (B,) is each row's preference index. ``grad`` says which rewards the penalty moves:
    ``"all"`` both sides; ``"own"`` only the row's own r_own, the others held fixed, as in the
    paper's per-agent objective of Eq. 6 (agent i moves r_i towards the other agents' rewards);
    ``"others"`` only the other preferences' r_j, which then follow the reward that the row's own
    preference infers from its own data. The value is the same for all three. Taught in Chapter 4
    (exercise 4.2); the choice is Chapter 6's ablation.
    """
    if grad not in CONSENSUS_GRAD:
        raise ValueError(f"grad must be one of {CONSENSUS_GRAD}, got {grad!r}.")
    _n, B, _ = rewards.shape
    r_own = rewards[own, torch.arange(B)]  # (B, d)
    if grad == "own":
        rewards = rewards.detach()
    elif grad == "others":
        r_own = r_own.detach()
    diff = r_own[None] - rewards  # (n, B, d)
    return torch.sqrt((diff**2).sum(-1) + 1e-12).sum(0).mean()


def chi2_regularizer(r_own: torch.Tensor, w: torch.Tensor, kind: str = "weighted") -> torch.Tensor:
    """ψ of Eq. 6/8 without its coefficient: the mean over rows of (ωᵀr)² or of ‖r‖².

    ``r_own`` (B, d) is each row's vector reward under its own preference and ``w`` (B, d) that preference.
    ``"weighted"`` is A.7's ψ(ωᵀr), which the paper used on DST and Mo-HalfCheetah; it leaves every direction of
    r that ω does not see free. ``"vector"`` is A.7's "ℓ2-norm between the predicted and expected Q-values",
    ‖Q(s,a) − γV(s′)‖², which the paper used on the other robots; with one preference and d = 1 both are
    IQ-Learn's χ². Taught in Chapter 4; the choice is Chapter 6's ablation.
    """
    if kind not in REGULARIZERS:
        raise ValueError(f"kind must be one of {REGULARIZERS}, got {kind!r}.")
    if kind == "weighted":
        return ((w * r_own).sum(-1) ** 2).mean()
    return (r_own**2).sum(-1).mean()


class MOIQ:
    """Multi-objective inverse soft-Q learning; with one preference and ``beta=0`` it is IQ-Learn."""

    def __init__(self, obs_dim: int, act_dim: int, preferences, beta: float = 5.0, hidden=(256, 256),
                 critic_lr: float = 3e-4, actor_lr: float = 3e-5, gamma: float = 0.99, tau: float = 0.005,
                 alpha: float = 0.01, reg_alpha: float = 0.5, loss: str = "value", use_target: bool = True,
                 absorbing: bool = False, consensus_grad: str = "all", regularizer: str = "weighted",
                 obs_low=None, obs_high=None):
        if loss not in ("value", "v0"):
            raise ValueError(f"loss must be 'value' or 'v0', got {loss!r}.")
        if consensus_grad not in CONSENSUS_GRAD:
            raise ValueError(f"consensus_grad must be one of {CONSENSUS_GRAD}, got {consensus_grad!r}.")
        if regularizer not in REGULARIZERS:
            raise ValueError(f"regularizer must be one of {REGULARIZERS}, got {regularizer!r}.")
        self.preferences = torch.as_tensor(preferences, dtype=torch.float32)
        _n, d = self.preferences.shape
        self.beta, self.gamma, self.tau, self.alpha = float(beta), gamma, tau, alpha
        self.chi2 = 1.0 / (4.0 * reg_alpha)
        self.loss, self.use_target, self.absorbing = loss, use_target, absorbing
        self.consensus_grad, self.regularizer = consensus_grad, regularizer
        self.actor = Actor(obs_dim, act_dim, d, hidden, obs_low, obs_high)
        self.critic = VectorCritic(obs_dim, act_dim, d, d, hidden, heads=1, obs_low=obs_low, obs_high=obs_high,
                                   absorbing=absorbing)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self._critic_params, self._target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        self.actor_opt = Adam(self.actor.parameters(), lr=actor_lr)
        self.critic_opt = Adam(self.critic.parameters(), lr=critic_lr)

    def with_absorbing(self, batch: Batch) -> tuple[Batch, torch.Tensor, torch.Tensor]:
        """``batch`` plus one s_abs → s_abs row per terminal row, with the preference of that row.

        Returns the longer batch, the index of the row each row came from (so flags such as
        "expert" carry over) and a mask of the absorbing rows. Without ``absorbing`` nothing is added.
        """
        rows = torch.arange(len(batch))
        if not self.absorbing or not (batch.done > 0).any():
            return batch, rows, torch.zeros(len(batch), dtype=torch.bool)
        ends = rows[batch.done > 0]
        k = len(ends)
        blank = lambda x: torch.zeros(k, *x.shape[1:])  # s_abs has no coordinates; the critic never reads them
        extra = Batch(blank(batch.obs), blank(batch.act), blank(batch.reward), blank(batch.next_obs),
                      torch.zeros(k), batch.pref[ends])
        is_abs = torch.cat([torch.zeros(len(batch), dtype=torch.bool), torch.ones(k, dtype=torch.bool)])
        return Batch.cat(batch, extra), torch.cat([rows, ends]), is_abs

    def forward(self, batch: Batch, is_abs: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Everything the critic loss needs, in one actor pass and one critic pass of (n + 1)·B rows.

        Returns ``rewards`` r_j(s,a) and ``bootstrap`` γ(1 − done)V̄(s′,ω_j) for every training
        preference j on every row, each (n, B, d), and ``v`` = V(s, ω_own) for the row's own
        preference, (B, d), with V(s,ω) = Q(s,ã,ω) − α log π(ã|s,ω)·1 from one sample ã ~ π(·|s,ω).
        ``is_abs`` marks absorbing-state rows (see :meth:`with_absorbing`).
        """
        n, B = len(self.preferences), len(batch)
        w_own = self.preferences[batch.pref]
        w_all = self.preferences.repeat_interleave(B, 0)  # rows ordered preference-major
        rep = lambda x: x.repeat(n, *([1] * (x.dim() - 1)))
        next_obs = rep(batch.next_obs)
        with torch.no_grad():  # π is fixed while the critic learns (Eq. 8)
            a, logp = self.actor.sample(torch.cat([next_obs, batch.obs]), torch.cat([w_all, w_own]))
        v_critic = self.critic_target if self.use_target else self.critic
        with torch.no_grad() if self.use_target else torch.enable_grad():
            v_next = v_critic(next_obs, a[: n * B], w_all)[0] - self.alpha * logp[: n * B, None]
            if self.absorbing:  # after a termination (and after s_abs) comes s_abs
                is_abs = torch.zeros(B, dtype=torch.bool) if is_abs is None else is_abs
                next_abs = rep((batch.done > 0) | is_abs)
                v_abs = v_critic.absorbing_value(self.preferences).repeat_interleave(B, 0)  # n values, not n·B
                v_next = torch.where(next_abs[:, None], v_abs, v_next)
        q = self.critic(torch.cat([rep(batch.obs), batch.obs]), torch.cat([rep(batch.act), a[n * B:]]),
                        torch.cat([w_all, w_own]))[0]
        logp_own, done = logp[n * B:], batch.done
        if self.absorbing:
            at_abs = torch.cat([rep(is_abs), is_abs])
            q_abs = self.critic.absorbing_value(self.preferences)  # (n, d)
            q = torch.where(at_abs[:, None], torch.cat([q_abs.repeat_interleave(B, 0), q_abs[batch.pref]]), q)
            logp_own = torch.where(is_abs, 0.0, logp_own)  # one action at s_abs: no entropy
            done = torch.zeros_like(done)  # every s′ now has a value
        v = q[n * B:] - self.alpha * logp_own[:, None]
        q, v_next = q[: n * B].view(n, B, -1), v_next.view(n, B, -1)
        rewards = inverse_soft_bellman(q, v_next, done, self.gamma)
        return rewards, q - rewards, v

    def all_rewards(self, batch: Batch) -> torch.Tensor:
        """r_j(s,a) = (T^π Q_j)(s,a) for every training preference j on every row, (n, B, d)."""
        return self.forward(batch)[0]

    def critic_loss(self, expert: Batch, policy: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        """The negative of Eq. 8 on expert rows and policy rows (μ = their union), with its parts."""
        batch, source, is_abs = self.with_absorbing(Batch.cat(expert, policy))
        is_expert = source < len(expert)
        w = self.preferences[batch.pref]
        rewards, bootstrap, v = self.forward(batch, is_abs)
        rows = torch.arange(len(batch))
        r_own = rewards[batch.pref, rows]
        scalar_r = (w * r_own).sum(-1)

        expert_term = scalar_r[is_expert].mean()
        if self.loss == "value":
            value_term = (w * (v - bootstrap[batch.pref, rows].detach())).sum(-1).mean()
        else:  # "v0": (1 − γ) E[V(s0)], expert states standing in for initial states
            value_term = (1 - self.gamma) * (w * v).sum(-1)[is_expert].mean()
        chi2_term = self.chi2 * chi2_regularizer(r_own, w, self.regularizer)
        several = self.beta > 0 and len(self.preferences) > 1
        consensus = consensus_penalty(rewards, batch.pref, self.consensus_grad) if several else torch.zeros(())
        loss = -expert_term + value_term + chi2_term + self.beta * consensus
        parts = {"critic_loss": loss, "expert_reward": expert_term, "value_term": value_term, "chi2": chi2_term,
                 "consensus": consensus, "policy_reward": scalar_r[~is_expert].mean() if (~is_expert).any() else 0.0}
        if self.absorbing:
            parts["absorbing_reward"] = scalar_r[is_abs].mean() if is_abs.any() else 0.0
        return loss, {k: float(torch.as_tensor(v).detach()) for k, v in parts.items()}

    def actor_loss(self, batch: Batch) -> torch.Tensor:
        """Eq. 9: E_μ[α log π(ã|s,ω) − ωᵀQ(s,ã,ω)]."""
        w = self.preferences[batch.pref]
        a, logp = self.actor.sample(batch.obs, w)
        q = (self.critic(batch.obs, a, w)[0] * w).sum(-1)
        return (self.alpha * logp - q).mean()

    def update(self, expert: Batch, policy: Batch) -> dict[str, float]:
        loss, info = self.critic_loss(expert, policy)
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        with frozen(self._critic_params):  # Eq. 9 moves π only; skip the critic's parameter gradients
            actor_loss = self.actor_loss(Batch.cat(expert, policy))
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        if self.use_target:
            soft_update(self._target_params, self._critic_params, self.tau)
        info["actor_loss"] = actor_loss.item()
        return info

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        for name in ("actor", "critic", "critic_target", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
