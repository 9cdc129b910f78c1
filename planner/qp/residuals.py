"""The residual check shared by the square solves, and their failure messages."""

from __future__ import annotations

import numpy as np

from ..errors import SolverFailure

RESIDUAL_TOLERANCE = 1e-6  # relative to the largest right-hand side: above it, the conditions are numerically singular

SINGULAR = "the conditions are singular: no unique motion satisfies them"
NUMERICALLY_SINGULAR = "the conditions are numerically singular for these times (check the knot spacing)"


def check_residual(residual: np.ndarray, right, columns: int = 1) -> float:
    """Raise SolverFailure when a residual exceeds RESIDUAL_TOLERANCE of the largest right-hand side (right:
    the right-hand sides, or their largest magnitude), at least 1, times the column count (for the residual
    of summed columns). A non-finite one fails too. Returns the largest |residual| (for a caller's own check)."""
    worst = float(np.abs(residual).max())
    if worst <= RESIDUAL_TOLERANCE * columns:  # within the bound whatever the right-hand sides: they need no measuring
        return worst
    largest = right if np.ndim(right) == 0 else np.abs(right).max()
    if not (worst <= RESIDUAL_TOLERANCE * max(1.0, largest) * columns):  # NaN compares False
        raise SolverFailure(NUMERICALLY_SINGULAR)
    return worst
