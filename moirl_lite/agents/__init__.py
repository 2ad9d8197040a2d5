"""Learning agents in torch: preference-conditioned SAC, IQ-Learn and MOIQ (paper Eq. 8, 9), behaviour cloning.

Each agent owns its networks and optimizers and exposes ``update(...)`` returning a dict of floats,
``act(obs, pref)`` and ``state_dict()`` / ``load_state_dict()`` for checkpoints. Taught in Chapter 4.
"""

from .bc import BC
from .buffer import Batch, ReplayBuffer
from .iq import MOIQ, chi2_regularizer, consensus_penalty, inverse_soft_bellman
from .sac import SAC

__all__ = ["BC", "MOIQ", "SAC", "Batch", "ReplayBuffer", "chi2_regularizer", "consensus_penalty", "inverse_soft_bellman"]
