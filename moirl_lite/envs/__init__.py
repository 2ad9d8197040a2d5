"""Environments: Deep Sea Treasure as an exact tabular MOMDP (more worlds come with later chapters)."""

from .dst import ACTION_NAMES, OBJECTIVES, TIME_LIMIT, DeepSeaTreasure, make_dst, sea_map

__all__ = ["ACTION_NAMES", "OBJECTIVES", "TIME_LIMIT", "DeepSeaTreasure", "make_dst", "sea_map"]
