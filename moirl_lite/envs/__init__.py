"""Environments: Deep Sea Treasure as an exact tabular MOMDP (Chapter 1) and with continuous moves (Chapter 4).

Importing this package registers ``moirl_lite/ContinuousDST-v0`` with gymnasium; :func:`make_env`
also registers MO-Gymnasium's environments. :class:`PreferenceEnv` scalarizes any of them by ω.
"""

from .continuous_dst import ENV_ID as CONTINUOUS_DST
from .continuous_dst import ContinuousDST, register_envs
from .dst import (
    ACTION_NAMES,
    OBJECTIVES,
    TIME_LIMIT,
    TREASURE_CELLS,
    DeepSeaTreasure,
    expert_policy,
    make_dst,
    sea_map,
    target_treasure,
)
from .preference import PreferenceEnv, make_env, reward_dim

register_envs()

__all__ = [
    "ACTION_NAMES",
    "CONTINUOUS_DST",
    "OBJECTIVES",
    "TIME_LIMIT",
    "TREASURE_CELLS",
    "ContinuousDST",
    "DeepSeaTreasure",
    "PreferenceEnv",
    "expert_policy",
    "make_dst",
    "make_env",
    "register_envs",
    "reward_dim",
    "sea_map",
    "target_treasure",
]
