"""The posterior network P̂(ω | τ) of MOIQ-PA (paper Eq. 7 and 10), and trajectory windows. Chapter 5.

P̂ reads a window of a trajectory's (s, a) pairs — 10 steps, or the whole trajectory — and
returns a categorical distribution over the n training preferences. Each pair is embedded by
an MLP and the embeddings are averaged over the window's real steps (a masked mean), so a
padded and an unpadded copy of the same window get the same prediction and windows of any
length share one network. A trajectory's prediction sums its windows' log-probabilities.

Eq. 10 maximizes E[log P̂(ω|τ)] over labelled expert trajectories and the agent's own
trajectories (whose ω is known); Eq. 7's extra term 2H(ω) is the entropy of the prior p(ω)
over training preferences, a constant for P̂, so it changes the objective's value, not its
gradient (:func:`posterior_objective` reports it).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from ..nets import ObsScaler, mlp
from ..optim import Adam


def trajectory_windows(lengths, window: int | None) -> np.ndarray:
    """Non-overlapping windows covering every trajectory exactly once, as rows (episode, start, stop).

    ``window=None`` gives one window per trajectory; otherwise windows of ``window`` steps from the
    start, the last one shorter if the length is not a multiple. Starts are relative to the
    trajectory. Taught in Chapter 5 (exercise).
    """
    rows = []
    for ep, n in enumerate(np.asarray(lengths, dtype=int)):
        if n <= 0:
            raise ValueError(f"Trajectory {ep} has length {n}.")
        step = n if window is None else int(window)
        if step <= 0:
            raise ValueError(f"window must be positive, got {window}.")
        rows += [(ep, s, min(s + step, n)) for s in range(0, n, step)]
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


def pack_windows(obs: np.ndarray, act: np.ndarray, starts: np.ndarray, windows: np.ndarray):
    """Stack windows into padded tensors: obs (W, L, o), act (W, L, a) and a bool mask (W, L).

    ``obs``/``act`` hold all trajectories' steps concatenated, ``starts`` each trajectory's first
    row; ``windows`` come from :func:`trajectory_windows`. L is the longest window.
    """
    L = int((windows[:, 2] - windows[:, 1]).max())
    W = len(windows)
    o = np.zeros((W, L, obs.shape[1]), dtype=np.float32)
    a = np.zeros((W, L, act.shape[1]), dtype=np.float32)
    mask = np.zeros((W, L), dtype=bool)
    for k, (ep, s, e) in enumerate(windows):
        rows = slice(starts[ep] + s, starts[ep] + e)
        o[k, : e - s], a[k, : e - s], mask[k, : e - s] = obs[rows], act[rows], True
    return torch.as_tensor(o), torch.as_tensor(a), torch.as_tensor(mask)


class PosteriorNet(nn.Module):
    """P̂(ω | window of (s, a)) as logits over the n training preferences."""

    def __init__(self, obs_dim: int, act_dim: int, n_prefs: int, hidden=(128, 128), obs_low=None, obs_high=None):
        super().__init__()
        self.scale = ObsScaler(obs_low, obs_high, obs_dim)
        self.embed = mlp(obs_dim + act_dim, hidden[-1], tuple(hidden[:-1]))
        self.head = nn.Linear(hidden[-1], n_prefs)

    def forward(self, obs: torch.Tensor, act: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.embed(torch.cat([self.scale(obs), act], -1)))  # (W, L, H)
        m = mask.unsqueeze(-1).to(h.dtype)
        pooled = (h * m).sum(1) / m.sum(1).clamp(min=1.0)
        return self.head(pooled)


def posterior_objective(logits: torch.Tensor, labels: torch.Tensor, prior_entropy: bool = True) -> torch.Tensor:
    """Eq. 10 on a batch: mean log P̂(ω|τ) of the true labels, plus Eq. 7's 2H(ω) for a uniform prior.

    Maximize it (minimize its negative). The constant 2H(ω) = 2 ln n is included when
    ``prior_entropy`` so the value is Eq. 7's; its gradient is Eq. 10's.
    """
    value = -nn.functional.cross_entropy(logits, labels)
    if prior_entropy:
        value = value + 2 * math.log(logits.shape[-1])
    return value


def predict_trajectories(net: PosteriorNet, obs, act, lengths, window: int | None) -> np.ndarray:
    """Log-posterior of each trajectory, (N, n): the sum of its windows' log-probabilities."""
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    windows = trajectory_windows(lengths, window)
    o, a, m = pack_windows(np.asarray(obs), np.asarray(act), starts, windows)
    with torch.inference_mode():
        logp = torch.log_softmax(net(o, a, m), -1).numpy()
    out = np.zeros((len(lengths), logp.shape[1]))
    np.add.at(out, windows[:, 0], logp)
    return out


class PreferenceAnnotator:
    """Algorithm 2's posterior side: trains P̂ (Eq. 10) and labels the unannotated demonstrations with ω̂.

    Labelled data are the annotated expert trajectories (their ``label``) and the agent's own
    recent episodes (the ω it acted under, ``keep`` per preference). Each :meth:`update` takes
    ``steps`` gradient steps on ``batch`` windows, half expert and half agent (Eq. 10's two
    expectations), then relabels every unannotated trajectory with its most probable preference.
    """

    def __init__(self, demos, preferences, window: int | None = None, hidden=(128, 128), lr: float = 1e-3,
                 batch: int = 64, steps: int = 1, keep: int = 20, obs_low=None, obs_high=None):
        self.W = np.asarray(preferences, dtype=np.float64)
        self.window, self.batch, self.steps, self.keep = window, batch, steps, keep
        labelled = np.flatnonzero(demos.annotated)
        if len(labelled) == 0:
            raise ValueError("MOIQ-PA needs at least one annotated demonstration (the paper uses one per preference).")
        self.labelled = demos.select(labelled)
        self.unlabelled = demos.select(np.flatnonzero(~demos.annotated)) if (~demos.annotated).any() else None
        self.label_index = self.labelled.preference_index(self.W, "label")
        self.true_index = self._correct_labels()
        self.net = PosteriorNet(demos.obs.shape[1], demos.act.shape[1], len(self.W), hidden, obs_low, obs_high)
        self.opt = Adam(self.net.parameters(), lr=lr)
        self.agent_episodes: list[dict] = []  # {"obs", "act", "pref"} of the agent's recent episodes
        self.predicted = self.predict()

    def _correct_labels(self) -> np.ndarray:
        """For each unannotated trajectory, the label its own expert's annotated trajectories carry.

        With accurate labels that is its true preference; with Table 4's wrong labels it is the
        wrong label of the same expert, which is what the posterior can be right about. −1 where
        no annotated trajectory shares the true preference (never counted as correct).
        """
        if self.unlabelled is None:
            return np.zeros(0, dtype=np.int64)
        from ..annotation import preference_key

        by_expert = {preference_key(w): int(j) for w, j in zip(self.labelled.preference, self.label_index)}
        return np.array([by_expert.get(preference_key(w), -1) for w in self.unlabelled.preference], dtype=np.int64)

    def add_agent_episode(self, obs, act, pref: int) -> None:
        self.agent_episodes.append({"obs": torch.as_tensor(np.asarray(obs), dtype=torch.float32),
                                    "act": torch.as_tensor(np.asarray(act), dtype=torch.float32), "pref": int(pref)})
        mine = [k for k, e in enumerate(self.agent_episodes) if e["pref"] == pref]
        if len(mine) > self.keep:
            del self.agent_episodes[mine[0]]

    def _sample(self, obs, act, lengths, labels, n: int, generator: torch.Generator) -> list:
        """``n`` windows drawn uniformly from these trajectories, as (obs rows, act rows, label)."""
        windows = trajectory_windows(lengths, self.window)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        pick = torch.randint(len(windows), (n,), generator=generator).numpy()
        return [(obs[starts[ep] + s: starts[ep] + e], act[starts[ep] + s: starts[ep] + e], labels[ep])
                for ep, s, e in windows[pick]]

    def update(self, generator: torch.Generator) -> float:
        """Eq. 10 steps on expert and agent windows, then relabel; returns the last objective value."""
        value = float("nan")
        for _ in range(self.steps):
            n_agent = self.batch // 2 if self.agent_episodes else 0
            items = self._sample(self.labelled.obs, self.labelled.act, self.labelled.lengths, self.label_index,
                                 self.batch - n_agent, generator)
            if n_agent:
                eps = self.agent_episodes
                items += self._sample(torch.cat([e["obs"] for e in eps]).numpy(),
                                      torch.cat([e["act"] for e in eps]).numpy(),
                                      np.array([len(e["obs"]) for e in eps]), [e["pref"] for e in eps],
                                      n_agent, generator)
            lengths = np.array([len(o) for o, _, _ in items])
            windows = np.stack([np.arange(len(items)), np.zeros(len(items), int), lengths], 1)
            o, a, m = pack_windows(np.concatenate([o for o, _, _ in items]), np.concatenate([a for _, a, _ in items]),
                                   np.concatenate([[0], np.cumsum(lengths)[:-1]]), windows)
            objective = posterior_objective(self.net(o, a, m), torch.as_tensor([y for *_, y in items]))
            self.opt.zero_grad()
            (-objective).backward()
            self.opt.step()
            value = float(objective.detach())
        self.predicted = self.predict()
        return value

    def predict(self) -> np.ndarray:
        """ω̂ index for every unannotated trajectory (most probable under P̂)."""
        if self.unlabelled is None:
            return np.zeros(0, dtype=np.int64)
        return predict_trajectories(self.net, self.unlabelled.obs, self.unlabelled.act, self.unlabelled.lengths,
                                    self.window).argmax(1)

    def accuracy(self) -> float:
        """Share of unannotated trajectories whose ω̂ is their true preference (NaN if there are none)."""
        return float(np.mean(self.predicted == self.true_index)) if len(self.true_index) else float("nan")

    def state_dict(self) -> dict:
        return {"net": self.net.state_dict(), "opt": self.opt.state_dict(), "agent_episodes": self.agent_episodes}

    def load_state_dict(self, state: dict) -> None:
        self.net.load_state_dict(state["net"])
        self.opt.load_state_dict(state["opt"])
        self.agent_episodes = list(state["agent_episodes"])
        self.predicted = self.predict()
