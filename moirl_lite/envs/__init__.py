"""Environments: Deep Sea Treasure as an exact tabular MOMDP (more worlds come with later chapters)."""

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

__all__ = [
    "ACTION_NAMES",
    "OBJECTIVES",
    "TIME_LIMIT",
    "TREASURE_CELLS",
    "DeepSeaTreasure",
    "expert_policy",
    "make_dst",
    "sea_map",
    "target_treasure",
]
