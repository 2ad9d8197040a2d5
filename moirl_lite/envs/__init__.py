"""Environments: Deep Sea Treasure as an exact tabular MOMDP (Chapter 1), with continuous moves
(Chapter 4), and the paper's MuJoCo locomotion tasks (Chapter 6).

Importing this package registers ``moirl_lite/ContinuousDST-v0``, ``moirl_lite/MoWalker-v0``,
``moirl_lite/MoAnt-v0`` and ``moirl_lite/MoHumanoid-v0`` with gymnasium; :func:`make_env`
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
from .mujoco import LOCOMOTION, MO_ANT, MO_HUMANOID, MO_WALKER, MoAnt, MoHumanoid, MoWalker
from .mujoco import register_envs as register_mujoco_envs
from .preference import PreferenceEnv, make_env, reward_dim

register_envs()
register_mujoco_envs()

__all__ = [
    "ACTION_NAMES",
    "CONTINUOUS_DST",
    "LOCOMOTION",
    "MO_ANT",
    "MO_HUMANOID",
    "MO_WALKER",
    "OBJECTIVES",
    "TIME_LIMIT",
    "TREASURE_CELLS",
    "ContinuousDST",
    "DeepSeaTreasure",
    "MoAnt",
    "MoHumanoid",
    "MoWalker",
    "PreferenceEnv",
    "expert_policy",
    "make_dst",
    "make_env",
    "register_envs",
    "register_mujoco_envs",
    "reward_dim",
    "sea_map",
    "target_treasure",
]
