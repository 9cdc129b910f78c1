"""The dense path: LAPACK ``gesv`` on the full coefficient system, for small problems (up to DENSE_LIMIT
unknowns, where one dense LU beats the other paths).

Its unknowns are the zero-padded (m, width) coefficients, a padding coefficient fixed to 0 by a row of its
own; its rows come in the order value rows, parameter rows, then the rest, so the right-hand side is
[values * h^order; identity; 0]. The matrix is kept column-major as a flat template of the entries that do
not depend on the intervals h, with the flat places and base weights of those that do; their scaling
min(h_other / h_side, 1)^order and the values' h^order come from one vector of powers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dgesv

from ..errors import SolverFailure
from .residuals import SINGULAR, check_residual

DENSE_LIMIT = 160  # unknowns up to which the automatic path is the dense LU of the full system


class DensePlan(NamedTuple):
    """The dense path's plan of a structure, for E h-dependent entries and `count` value rows."""

    n: int
    template: np.ndarray  # (n * n,) the column-major matrix, 0 at the h-dependent entries
    index: np.ndarray  # (E,) flat places of the h-dependent entries
    base: np.ndarray  # (E,) their base weights
    segment: np.ndarray  # (E + count,) the other segment of each entry, then the segment of each value row
    side: np.ndarray  # (E,) the segment of each entry's own column
    power: np.ndarray  # (E + count,) the order of each entry's row, then of each value row (float: pow() skips a cast)
    free: tuple  # (rows, columns - dof) of the unit right-hand sides of the free parameters


def dense_plan(structure) -> DensePlan:
    """The plan of the dense path for a Structure (see the module docstring)."""
    layout = structure.layout
    rows, cols, base, (index, side, other, order) = structure.entries()
    rank = np.empty(structure.n_rows, dtype=int)
    first = np.concatenate([structure.value_rows, structure.free])
    rank[np.concatenate([first, np.setdiff1d(np.arange(structure.n_rows), first)])] = np.arange(structure.n_rows)
    rows = rank[rows]
    n = layout.m * layout.width
    fixed = np.ones(base.size, dtype=bool)
    fixed[index] = False
    if not layout.uniform:
        cols = layout.slots[cols]
        padding = np.setdiff1d(np.arange(n), layout.slots)
        rows = np.concatenate([rows, structure.n_rows + np.arange(padding.size)])
        cols = np.concatenate([cols, padding])
        base = np.concatenate([base, np.ones(padding.size)])
        fixed = np.concatenate([fixed, np.ones(padding.size, dtype=bool)])
    flat = cols * n + rows  # column-major: the matrix goes to LAPACK without a copy
    template = np.zeros(n * n)
    np.add.at(template, flat[fixed], base[fixed])  # sums the entries of a segment matched with itself
    count, free = structure.value_rows.size, structure.free.size
    return DensePlan(
        n,
        template,
        flat[index],
        base[index],
        np.concatenate([other, structure.value_segment]),
        side,
        np.concatenate([order, structure.value_order]).astype(float),
        (count + np.arange(free), np.arange(free)),
    )


def solve_dense(structure, h: np.ndarray, values: list, dof: int) -> tuple[np.ndarray, tuple]:
    """(m, dof + free, width) coefficients of X0 and N for intervals h (m,) [s] and the values of the VALUE
    blocks; and (value rows (count, n), their right-hand sides (count, dof), residuals (count, dof), the largest
    |residual| of every row and column), with which the motion's conditions are checked without evaluating it.
    Raises SolverFailure if singular."""
    n, template, index, base, segment, side, power, free = structure.dense()
    scaled, count = index.size, segment.size - index.size
    factor = h.take(segment)  # (E + count,) min(h_other / h_side, 1)^order for the entries, h^order for the value rows
    if scaled:  # (take and put: cheaper than fancy indexing on these few entries)
        ratio = factor[:scaled]
        ratio /= h.take(side)
        np.minimum(ratio, 1.0, out=ratio)
    factor **= power
    matrix = template.copy()
    if scaled:
        matrix.put(index, base * factor[:scaled])
    matrix = matrix.reshape(n, n).T  # the column-major matrix
    right = np.zeros((n, dof + free[0].size))
    given = structure.write_values(values, right[:count, :dof])
    given *= factor[scaled:, None]
    if free[0].size:
        right[:, dof:][free] = 1.0
    _, _, x, info = dgesv(matrix, right)
    if info > 0:
        raise SolverFailure(SINGULAR)
    residual = matrix.dot(x)  # .dot: half the call overhead of @ on small arrays
    residual -= right
    worst = check_residual(residual, right)
    layout = structure.layout
    coefficients = x.T.reshape(right.shape[1], layout.m, layout.width).transpose(1, 0, 2)
    return coefficients, (matrix[:count], right[:count, :dof], residual[:count, :dof], worst)
