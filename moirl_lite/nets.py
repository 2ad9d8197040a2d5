"""Networks conditioned on a preference ω: a tanh-Gaussian actor π(a|s,ω) and a vector critic Q(s,a,ω) ∈ ℝᵈ.

Both take ω as an extra input, which is how one network serves every preference (paper A.1:
"Q(s,a,ω_i) ≈ Q_i(s,a)", "π(s,a,ω_i) ≈ π_i(s,a)"). Observations from a bounded box are mapped to
[-1, 1] first. Taught in Chapter 4.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class MLP(nn.Sequential):
    """Linear layers of the given widths with ReLU between them, stored as ``nn.Sequential`` stores them (the
    same ``state_dict``). ``forward`` makes the calls the Sequential would, without one module call per layer:
    on the networks of this book those calls cost a few percent of an update (Chapter 0, "What training costs").
    """

    def __init__(self, n_in: int, n_out: int, hidden: tuple[int, ...]):
        layers: list[nn.Module] = []
        for width in hidden:
            layers += [nn.Linear(n_in, width), nn.ReLU(inplace=True)]
            n_in = width
        layers.append(nn.Linear(n_in, n_out))
        super().__init__(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self:  # in-place ReLU: one fresh block fewer per layer
            x = F.linear(x, layer.weight, layer.bias) if isinstance(layer, nn.Linear) else torch.relu_(x)
        return x


mlp = MLP  # the name the agents build their networks with


class ObsScaler(nn.Module):
    """Affine map of a box onto [-1, 1]; identity where a bound is infinite.

    The box is the observation space's own, or mean ± std of the demonstrations' states for unbounded dimensions,
    which standardizes them (``moirl_lite.train.observation_bounds``). The map is stored with the weights.
    """

    def __init__(self, low=None, high=None, dim: int | None = None):
        super().__init__()
        if low is None:
            low, high = -np.ones(dim), np.ones(dim)
        low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        finite = np.isfinite(low) & np.isfinite(high) & (high > low)
        low, high = np.where(finite, low, -1.0), np.where(finite, high, 1.0)  # MuJoCo's boxes are unbounded
        center, half = (high + low) / 2, (high - low) / 2
        self.register_buffer("center", torch.as_tensor(center, dtype=torch.float32))
        self.register_buffer("halfwidth", torch.as_tensor(half, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.center) / self.halfwidth


class Actor(nn.Module):
    """π(a | s, ω): a Gaussian squashed by tanh into the action box [-1, 1]^|A| (Haarnoja et al. 2018)."""

    def __init__(self, obs_dim: int, act_dim: int, pref_dim: int, hidden=(256, 256), obs_low=None, obs_high=None):
        super().__init__()
        self.scale = ObsScaler(obs_low, obs_high, obs_dim)
        self.net = mlp(obs_dim + pref_dim, 2 * act_dim, tuple(hidden))
        self.act_dim = act_dim

    def _dist(self, obs, pref):
        mean, log_std = self.net(torch.cat([self.scale(obs), pref], -1)).chunk(2, -1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, obs: torch.Tensor, pref: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterized action and its log-probability log π(a|s,ω), shaped (B, |A|) and (B,)."""
        mean, log_std = self._dist(obs, pref)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        log_gauss = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_jacobian = (2 * (math.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1)
        return a, log_gauss - log_jacobian

    def act(self, obs: torch.Tensor, pref: torch.Tensor) -> torch.Tensor:
        """The action of :meth:`sample` from the same draw, without its log-probability (acting in training)."""
        mean, log_std = self._dist(obs, pref)
        return torch.tanh(mean + log_std.exp() * torch.randn_like(mean))

    def mode(self, obs: torch.Tensor, pref: torch.Tensor) -> torch.Tensor:
        """The deterministic action tanh(mean), used for evaluation and behaviour cloning."""
        return torch.tanh(self._dist(obs, pref)[0])


class VectorCritic(nn.Module):
    """Q(s, a, ω) ∈ ℝᵈ, with ``heads`` independent copies (2 for SAC's clipped double Q).

    ``forward`` returns shape ``(heads, B, d)``. With ``absorbing=True`` the critic also has
    Q(s_abs, ω) ∈ ℝᵈ, the value of the absorbing state that every episode enters when it
    terminates (Kostrikov et al. 2019, "DAC"); it depends on ω only, since nothing is decided there.
    """

    def __init__(self, obs_dim: int, act_dim: int, pref_dim: int, reward_dim: int, hidden=(256, 256),
                 heads: int = 1, obs_low=None, obs_high=None, absorbing: bool = False):
        super().__init__()
        self.scale = ObsScaler(obs_low, obs_high, obs_dim)
        self.heads = nn.ModuleList(mlp(obs_dim + act_dim + pref_dim, reward_dim, tuple(hidden)) for _ in range(heads))
        self.absorbing = mlp(pref_dim, reward_dim, (64,)) if absorbing else None

    def forward(self, obs, act, pref) -> torch.Tensor:
        x = torch.cat([self.scale(obs), act, pref], -1)
        return torch.stack([head(x) for head in self.heads])

    def absorbing_value(self, pref) -> torch.Tensor:
        """Q(s_abs, ω) = V(s_abs, ω), shaped (B, d)."""
        if self.absorbing is None:
            raise ValueError("This critic was built without an absorbing state (absorbing=False).")
        return self.absorbing(pref)


def soft_update(target: list[torch.Tensor], source: list[torch.Tensor], tau: float) -> None:
    """Polyak averaging θ_target ← (1 − τ) θ_target + τ θ, in one multi-tensor call (as torch's own EMA does).

    Takes parameter lists, which an agent keeps: listing a module's parameters walks its submodules."""
    with torch.no_grad():
        torch._foreach_lerp_(target, source, tau)


@contextlib.contextmanager
def frozen(params: list[torch.Tensor]):
    """No parameter gradients for ``params`` inside the block (the actor step through a critic, Eq. 9)."""
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def save_actor(actor: Actor, path, meta: dict) -> None:
    """Save an actor's weights and what is needed to rebuild it (``meta`` must hold plain values), atomically."""
    import json

    from .files import atomic_path

    with atomic_path(path) as tmp:
        torch.save({"actor": actor.state_dict(), "meta": json.dumps(meta)}, tmp)


def load_actor(path) -> tuple[Actor, dict]:
    """Rebuild an actor saved by :func:`save_actor` (``torch.load(weights_only=True)``); ``ValueError`` naming
    the file if it is not one."""
    import json

    try:
        state = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such actor file.") from None
    except Exception as err:  # torch raises pickle, zip and runtime errors alike for a file that is not an actor
        raise ValueError(f"{path}: not a saved actor ({type(err).__name__}: {str(err).splitlines()[0][:120]}).") from None
    try:
        meta = json.loads(state["meta"])
        actor = Actor(meta["obs_dim"], meta["act_dim"], meta["pref_dim"], tuple(meta["hidden"]),
                      meta.get("obs_low"), meta.get("obs_high"))
        actor.load_state_dict(state["actor"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path}: not a saved actor ({type(err).__name__}: {str(err).splitlines()[0][:120]}).") from None
    return actor.eval(), meta
