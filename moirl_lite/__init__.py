"""moirl_lite: multi-objective inverse RL, small and tested — the library behind the book.

The public surface the book and its exercises use. Each function's docstring names the paper
equation it implements and the chapter that teaches it.
"""

from .config import apply_numerics_mode, budget, fast_mode, seed_everything

apply_numerics_mode()  # before torch's first matrix product: replays must not depend on the processor
from .preferences import (
    projection_sweep,
    simplex_grid,
    sweep_for,
    transfer_sweep,
    validate_preference,
    validate_preferences,
)

__version__ = "0.1.0"

__all__ = [
    "apply_numerics_mode",
    "budget",
    "fast_mode",
    "projection_sweep",
    "seed_everything",
    "simplex_grid",
    "sweep_for",
    "transfer_sweep",
    "validate_preference",
    "validate_preferences",
]
