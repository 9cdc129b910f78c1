"""The coefficients path: the full square coefficient system (n_vars, n_vars), as a band or through SuperLU.

Rows are sorted by their first column; where that leaves a narrow band (every family but periodic ends),
LAPACK's banded LU (``gbsv``) solves it, else SuperLU. Also the banded residual and the SuperLU solve that
the knot-state path shares.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from ..errors import SolverFailure
from .residuals import SINGULAR, check_residual

BAND_LIMIT = 64  # lower + upper bandwidth up to which a banded LU is used instead of SuperLU


def banded_residual(band: np.ndarray, lower: int, upper: int, x: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Residual of one system (x and right (n,), e.g. summed columns: a near-singular system shows in any
    combination of right-hand sides, and this costs one column instead of all), a diagonal at a time."""
    n = band.shape[1]
    residual = -right
    for offset in range(-lower, upper + 1):
        lo, hi = max(0, -offset), n - max(0, offset)
        residual[lo:hi] += band[upper - offset, lo + offset : hi + offset] * x[lo + offset : hi + offset]
    return residual


def sparse_solve(n: int, rows, cols, vals, right) -> np.ndarray:
    """SuperLU on the (n, n) matrix with entries (rows, cols, vals), duplicates summed; residual checked.
    right: (n, columns)."""
    import scipy.sparse as sparse  # here: scipy.sparse costs ~0.1 s of `import planner`, and only this path needs it
    import scipy.sparse.linalg as sparse_linalg

    matrix = sparse.csc_matrix((vals, (rows, cols)), shape=(n, n))
    try:
        solution = sparse_linalg.splu(matrix).solve(right)
    except RuntimeError:
        raise SolverFailure(SINGULAR) from None
    check_residual(matrix @ solution - right, right)
    return solution


def solve_coefficient_system(n: int, rows, cols, vals, right) -> tuple[np.ndarray, str]:
    """(n, columns) solution of the square sparse system with entries (rows, cols, vals) and right-hand sides
    right (n, columns), and the backend: 'banded-lu' or 'sparse-lu'."""
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    first = np.minimum.reduceat(cols, starts)
    order = np.argsort(first, kind="stable")
    new_row = np.empty(n, dtype=int)
    new_row[order] = np.arange(n)
    r = new_row[rows]
    lower, upper = int(np.max(r - cols)), int(np.max(cols - r))
    if lower >= 0 and upper >= 0 and lower + upper < BAND_LIMIT:
        banded = np.zeros((lower + upper + 1, n))
        banded[upper + r - cols, cols] = vals
        permuted = right[order]
        try:
            solution = solve_banded((lower, upper), banded, permuted, check_finite=False)
        except np.linalg.LinAlgError:
            raise SolverFailure(SINGULAR) from None
        ones = np.ones(right.shape[1])
        check_residual(banded_residual(banded, lower, upper, solution @ ones, permuted @ ones), permuted, right.shape[1])
        return solution, "banded-lu"
    return sparse_solve(n, rows, cols, vals, right), "sparse-lu"
