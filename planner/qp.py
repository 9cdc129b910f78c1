"""Coefficient-space QPs shared by every family.

Unknowns are the normalized coefficients of every segment, segment-major (x[offset_i + k] = c_{i,k}).
Conditions (interpolation, boundary states, continuity) are linear rows that depend on the times only,
so one factorization serves every joint: the joints are right-hand-side columns. The cost is the exact
integral of a squared time derivative (block-diagonal Gram matrices).

Every family here has as many conditions as coefficients once the boundary values it leaves free are
counted as parameters ``z``; so the QP is solved by null-space elimination through one square
factorization, x = X0 + N z:

- no freedom: x = X0 (direct solve: dense LU when small, SuperLU on the sparse banded matrix otherwise);
- freedom, no limits: z minimizes the reduced cost (a small dense solve);
- freedom and limits: z solves a small dense QP whose inequalities bound velocity/acceleration/jerk at
  collocation points, through CasADi ``conic`` (qpOASES) or qpsolvers (OSQP). Solver objects are cached
  by problem structure. The result is then checked exactly (root-based peaks); where a limit is still
  exceeded between collocation points, that bound is tightened by limit/peak and the QP is solved again.
"""
from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import warnings
from functools import lru_cache
from math import factorial

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg
from scipy.linalg import solve_banded

from .caps import CAPS
from .errors import InfeasibleProblem, InvalidProblem, SolverFailure, SolverTimeout
from .trajectory import PiecewisePolynomial

DENSE_LIMIT = 160  # unknowns up to which a dense LU beats building a sparse one
COLLOCATION_POINTS = 16  # per segment, ends included, for limit inequalities
TIGHTENING_ROUNDS = 8
LIMIT_TOLERANCE = 1e-9  # relative: a peak up to limit * (1 + tol) meets the limit
QUANTITY_ORDER = {"velocity": 1, "acceleration": 2, "jerk": 3}


def _falling(k: np.ndarray, order: int) -> np.ndarray:
    """k! / (k - order)! for each k (0 where k < order)."""
    out = np.zeros(k.shape, dtype=float)
    ok = k >= order
    out[ok] = [factorial(int(i)) // factorial(int(i) - order) for i in k[ok]]
    return out


_ARANGE = np.arange(16)


@lru_cache(maxsize=128)
def _end_weights(width: int, order: int, tau: float) -> np.ndarray:
    """(width,) d^order/dtau^order of tau^k at tau = 0 or 1: k!/(k-order)! tau^(k-order)."""
    k = np.arange(width)
    w = _falling(k, order) * (np.ones(width) if tau else (k == order))
    w.flags.writeable = False
    return w


@lru_cache(maxsize=64)
def gram(degree: int, order: int) -> np.ndarray:
    """(degree+1, degree+1) G with int_0^1 (d^order p / dtau^order)^2 dtau = c^T G c."""
    k = np.arange(degree + 1)
    f = _falling(k, order)
    power = np.maximum(k[:, None] + k[None, :] - 2 * order + 1, 1)
    g = np.outer(f, f) / power
    return np.where((k[:, None] >= order) & (k[None, :] >= order), g, 0.0)


class _Structure:
    """The interval-independent part of a set of conditions: sparsity, base weights, and how each block's
    entries and right-hand sides scale with the interval lengths h. Cached per problem structure (family,
    segment count, options), so a repeated structure skips rebuilding its rows."""

    def __init__(self, blocks: list[dict], n_vars: int):
        self.n_rows = sum(b["count"] for b in blocks)
        self.blocks = [(b["kind"], b["left"], b["right"], b["order"], b["base"], b["split"]) for b in blocks]
        counts = [b["count"] for b in blocks]
        widths = [b["cols"].shape[1] for b in blocks]
        self.rows = np.repeat(np.arange(self.n_rows), np.repeat(widths, counts))
        self.cols = np.concatenate([b["cols"].ravel() for b in blocks])
        self.keep = np.concatenate([b["base"].ravel() for b in blocks]) != 0
        self.rows, self.cols = self.rows[self.keep], self.cols[self.keep]
        kind = np.repeat([b["kind"] for b in blocks], counts)
        self.value_rows = np.flatnonzero(kind == _VALUE)
        self.parameter = kind == _PARAMETER
        self.value_segment = np.concatenate([b["left"] for b in blocks])[self.value_rows]
        self.value_order = np.repeat([b["order"] for b in blocks], counts)[self.value_rows]
        self.n_vars = n_vars

    def matrix_entries(self, h: np.ndarray) -> np.ndarray:
        """Entry values for intervals h. Condition rows keep their weights (row and entries scale alike);
        a continuity row is scaled by min(h_left, h_right)^order, so each side gets (min / h_side)^order."""
        parts = []
        for kind, left, right, order, base, split in self.blocks:
            if kind != _ZERO or order == 0:
                parts.append(base.ravel())
                continue
            scale = np.minimum(h[left], h[right]) ** order
            scaled = base.copy()
            scaled[:, :split] *= (scale / h[left] ** order)[:, None]
            scaled[:, split:] *= (scale / h[right] ** order)[:, None]
            parts.append(scaled.ravel())
        return np.concatenate(parts)[self.keep]


_VALUE, _PARAMETER, _ZERO = 0, 1, 2
_STRUCTURES: dict = {}
_STRUCTURE_CACHE_SIZE = 256
_STRUCTURE_MAX_VARS = 4096  # larger problems are rarely repeated and their rows are cheap relative to the rest


class CoefficientSpace:
    """Linear conditions on the coefficients of a piecewise polynomial with fixed breaks.

    breaks: (m+1,) times [s]; degrees: (m,) per-segment degree; dof: number of joints (rhs columns).
    structure: a hashable key naming the sequence of conditions a family adds (e.g. its name, segment count
    and options); with it, the rows are built once and reused for every problem of that structure.
    """

    def __init__(self, breaks: np.ndarray, degrees, dof: int, structure=None):
        self.breaks = np.asarray(breaks, dtype=float)
        self.h = np.diff(self.breaks)
        m = self.h.size
        self.degrees = np.broadcast_to(np.asarray(degrees, dtype=int), (m,)).copy()
        self.width = int(self.degrees.max()) + 1
        self.offsets = np.concatenate([[0], np.cumsum(self.degrees + 1)[:-1]])
        self.n_vars = int((self.degrees + 1).sum())
        self.uniform = bool((self.degrees == self.width - 1).all())
        self.dof = dof
        self._key = structure
        self._structure = _STRUCTURES.get(structure) if structure is not None else None
        self._blocks: list[dict] = []
        self._values: list[tuple[np.ndarray, int]] = []

    # ----- building conditions -----
    def _weights(self, segments: np.ndarray, tau: float, order: int) -> tuple[np.ndarray, np.ndarray]:
        """(k, width) columns and weights of d^order q / dtau^order at tau (0 or 1) of each segment."""
        w = _end_weights(self.width, order, tau)
        if self.uniform:
            w = np.repeat(w[None, :], segments.size, axis=0)
        else:
            w = np.where(_ARANGE[None, : self.width] <= self.degrees[segments][:, None], w[None, :], 0.0)
        return self.offsets[segments][:, None] + _ARANGE[None, : self.width], w

    def condition(self, segments, tau: float, order: int, values=None) -> None:
        """d^order q / dt^order at (segment, tau) equals values (k, dof) or (dof,); None: a free parameter.

        The row is multiplied by h^order, which keeps every entry O(1) in normalized time."""
        segments = np.atleast_1d(np.asarray(segments, dtype=int))
        if values is not None:
            self._values.append((np.asarray(values, dtype=float), segments.size))
        if self._structure is None:
            cols, w = self._weights(segments, tau, order)
            kind = _PARAMETER if values is None else _VALUE
            self._blocks.append({"cols": cols, "base": w, "left": segments, "right": segments, "order": order, "kind": kind, "count": segments.size, "split": self.width})

    def match(self, left, tau_left: float, right, tau_right: float, order: int) -> None:
        """d^order q / dt^order equal at (left, tau_left) and (right, tau_right): continuity or wrap-around.

        The row is multiplied by min(h_left, h_right)^order."""
        if self._structure is not None:
            return
        left = np.atleast_1d(np.asarray(left, dtype=int))
        right = np.atleast_1d(np.asarray(right, dtype=int))
        cl, wl = self._weights(left, tau_left, order)
        cr, wr = self._weights(right, tau_right, order)
        self._blocks.append(
            {"cols": np.concatenate([cl, cr], axis=1), "base": np.concatenate([wl, -wr], axis=1),
             "left": left, "right": right, "order": order, "kind": _ZERO, "count": left.size, "split": self.width}
        )

    # ----- solving -----
    def _assemble(self):
        structure = self._structure
        if structure is None:
            structure = _Structure(self._blocks, self.n_vars)
            if self._key is not None and self.n_vars <= _STRUCTURE_MAX_VARS:
                if len(_STRUCTURES) >= _STRUCTURE_CACHE_SIZE:
                    _STRUCTURES.pop(next(iter(_STRUCTURES)))
                _STRUCTURES[self._key] = structure
        vals = structure.matrix_entries(self.h)
        rhs = np.zeros((structure.n_rows, self.dof))
        if self._values:
            values = np.empty((structure.value_rows.size, self.dof))
            at = 0
            for v, count in self._values:  # each block: (count, dof) or (dof,), broadcast by assignment
                values[at : at + count] = v
                at += count
            rhs[structure.value_rows] = values * (self.h[structure.value_segment] ** structure.value_order)[:, None]
        return structure.n_rows, structure.rows, structure.cols, vals, rhs, structure.parameter

    def basis(self) -> tuple[np.ndarray, np.ndarray, str]:
        """Null-space form of the conditions: X0 (n_vars, dof), N (n_vars, f) with x = X0 + N z; backend."""
        n_rows, rows, cols, vals, rhs, parameter = self._assemble()
        if n_rows != self.n_vars:
            raise SolverFailure(f"internal: {n_rows} conditions for {self.n_vars} coefficients")
        free = np.flatnonzero(parameter)
        if free.size:
            unit = np.zeros((n_rows, free.size))
            unit[free, np.arange(free.size)] = 1.0
            right = np.concatenate([rhs, unit], axis=1)
        else:
            right = rhs
        if self.n_vars <= DENSE_LIMIT:
            matrix = np.bincount(rows * n_rows + cols, vals, n_rows * n_rows).reshape(n_rows, n_rows)
            try:
                solution = np.linalg.solve(matrix, right)
            except np.linalg.LinAlgError:
                raise SolverFailure("the conditions are singular: no unique motion satisfies them") from None
            residual = matrix @ solution - right
            backend = "dense-lu"
        else:
            solution, residual, backend = _solve_large(n_rows, rows, cols, vals, right)
        scale = max(1.0, float(np.max(np.abs(right)))) * (right.shape[1] if residual.ndim == 1 else 1)  # 1-D: summed columns
        if not np.all(np.isfinite(solution)) or np.max(np.abs(residual), initial=0.0) > 1e-6 * scale:
            raise SolverFailure("the conditions are numerically singular for these times (check the knot spacing)")
        return solution[:, : self.dof], solution[:, self.dof :], backend

    def cost_matrix(self, order: int) -> sparse.csr_matrix:
        """Block-diagonal H with sum_i int (d^order q_i/dt^order)^2 dt = x^T H x."""
        blocks = [gram(int(d), order) * h ** (1 - 2 * order) for d, h in zip(self.degrees, self.h)]
        return sparse.block_diag(blocks, format="csr")

    def trajectory(self, x: np.ndarray) -> PiecewisePolynomial:
        """PiecewisePolynomial from the stacked coefficients x (n_vars, dof)."""
        m = self.h.size
        if self.uniform:
            coefficients = x.reshape(m, self.width, self.dof).transpose(0, 2, 1).copy()
            return PiecewisePolynomial(self.breaks, coefficients, self.degrees)
        coefficients = np.zeros((m, self.dof, self.width))
        k = np.arange(self.width)
        index = self.offsets[:, None] + np.minimum(k[None, :], self.degrees[:, None])
        values = x[index]  # (m, width, dof)
        values = np.where((k[None, :] <= self.degrees[:, None])[:, :, None], values, 0.0)
        coefficients[:] = values.transpose(0, 2, 1)
        return PiecewisePolynomial(self.breaks, coefficients, self.degrees)

    def solve(self, cost_order: int) -> tuple[PiecewisePolynomial, dict]:
        """Equality-constrained QP: min sum int (q^(cost_order))^2 dt over the conditions."""
        started = time.perf_counter()
        x0, null, backend = self.basis()
        if null.shape[1]:
            x0 = x0 + null @ self._reduced_minimizer(x0, null, cost_order)
            backend += "+reduced-kkt"
        return self.trajectory(x0), {"backend": backend, "solve_time_s": time.perf_counter() - started}

    def _reduced_minimizer(self, x0: np.ndarray, null: np.ndarray, cost_order: int) -> np.ndarray:
        h = self.cost_matrix(cost_order)
        hn = h @ null
        reduced = null.T @ hn
        linear = hn.T @ x0
        if np.linalg.cond(reduced) > 1e12:
            raise InvalidProblem(
                f"the cost (order {cost_order} derivative) does not determine the free boundary values; "
                "choose a higher-order cost or fix more boundary values"
            )
        return np.linalg.solve(reduced, -linear)

    def solve_with_limits(self, cost_order: int, limits: dict[str, np.ndarray], backend: str) -> tuple[PiecewisePolynomial, dict]:
        """Inequality QP: the cost over the conditions, with |q^(r)| <= limit_r at collocation points.

        limits: {quantity: (dof,)}; backend: 'qpoases' or 'osqp'. Raises InfeasibleProblem.
        """
        started = time.perf_counter()
        x0, null, basis_backend = self.basis()
        free = null.shape[1]
        if free == 0:
            trajectory = self.trajectory(x0)
            _raise_if_violated(trajectory, limits, "the knots and boundary values leave no freedom, and")
            return trajectory, {"backend": basis_backend, "solve_time_s": time.perf_counter() - started}
        h = self.cost_matrix(cost_order)
        hn = h @ null
        reduced = null.T @ hn
        reduced = 0.5 * (reduced + reduced.T)
        linear = hn.T @ x0  # (f, dof)
        rows, orders = self._collocation(limits)
        g = rows @ null  # (c, f)
        offset = rows @ x0  # (c, dof)
        tighten = {q: np.ones(self.dof) for q in orders}
        count = rows.shape[0] // len(orders)
        z = np.zeros((free, self.dof))
        for _ in range(TIGHTENING_ROUNDS):
            for j in range(self.dof):
                bound = np.concatenate([np.full(count, limits[q][j] * tighten[q][j]) for q in orders])
                z[:, j] = _solve_small_qp(backend, 2 * reduced, 2 * linear[:, j], g, -bound - offset[:, j], bound - offset[:, j])
            trajectory = self.trajectory(x0 + null @ z)
            worst = 1.0
            peak_values, _ = trajectory.peaks([QUANTITY_ORDER[q] for q in orders])
            for q, value in zip(orders, peak_values):
                ratio = np.abs(value) / limits[q]
                worst = max(worst, float(ratio.max()))
                over = ratio > 1 + LIMIT_TOLERANCE
                tighten[q][over] /= ratio[over]
            if worst <= 1 + LIMIT_TOLERANCE:
                name = "casadi-qpoases" if backend == "qpoases" else "qpsolvers-osqp"
                return trajectory, {"backend": f"{basis_backend}+{name}", "solve_time_s": time.perf_counter() - started}
        raise InfeasibleProblem(
            f"enforce_limits: the QP meets the limits only at collocation points; after {TIGHTENING_ROUNDS} "
            "tightening rounds a limit is still exceeded between them"
        )

    def _collocation(self, limits: dict[str, np.ndarray]):
        """Sparse rows evaluating each limited quantity at COLLOCATION_POINTS per segment (time units)."""
        tau = np.linspace(0.0, 1.0, COLLOCATION_POINTS)
        m = self.h.size
        k = np.arange(self.width)
        blocks, orders = [], []
        for q in ("velocity", "acceleration", "jerk"):
            if q not in limits:
                continue
            r = QUANTITY_ORDER[q]
            w = _falling(k, r)[None, :] * tau[:, None] ** np.maximum(k - r, 0)[None, :]  # (P, width)
            seg = np.repeat(np.arange(m), COLLOCATION_POINTS)
            vals = w[np.tile(np.arange(COLLOCATION_POINTS), m)] / self.h[seg][:, None] ** r
            vals = np.where(k[None, :] <= self.degrees[seg][:, None], vals, 0.0)
            cols = self.offsets[seg][:, None] + k[None, :]
            row_index = np.repeat(np.arange(seg.size), self.width)
            blocks.append(sparse.csr_matrix((vals.ravel(), (row_index, cols.ravel())), shape=(seg.size, self.n_vars)))
            orders.append(q)
        return sparse.vstack(blocks, format="csr"), orders


def _solve_large(n: int, rows, cols, vals, right):
    """Square sparse solve. Rows are sorted by their first column; when that leaves a narrow band
    (every family but periodic ends), LAPACK's banded LU (gbsv) solves it, else SuperLU."""
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    first = np.minimum.reduceat(cols, starts)
    order = np.argsort(first, kind="stable")
    new_row = np.empty(n, dtype=int)
    new_row[order] = np.arange(n)
    r = new_row[rows]
    lower, upper = int(np.max(r - cols)), int(np.max(cols - r))
    if lower >= 0 and upper >= 0 and lower + upper < 64:
        banded = np.zeros((lower + upper + 1, n))
        banded[upper + r - cols, cols] = vals
        permuted = right[order]
        try:
            solution = solve_banded((lower, upper), banded, permuted, check_finite=False)
        except np.linalg.LinAlgError:
            raise SolverFailure("the conditions are singular: no unique motion satisfies them") from None
        # residual of the summed columns, one diagonal of the band at a time: a near-singular system shows
        # in any combination of right-hand sides, and this costs one column instead of all
        combined = solution.sum(axis=1)
        residual = -permuted.sum(axis=1)
        for offset in range(-lower, upper + 1):
            lo, hi = max(0, -offset), n - max(0, offset)
            residual[lo:hi] += banded[upper - offset, lo + offset : hi + offset] * combined[lo + offset : hi + offset]
        return solution, residual, "banded-lu"
    else:
        matrix = sparse.csc_matrix((vals, (rows, cols)), shape=(n, n))
        try:
            solution = sparse_linalg.splu(matrix).solve(right)
        except RuntimeError:
            raise SolverFailure("the conditions are singular: no unique motion satisfies them") from None
        residual = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n)) @ solution - right
        return solution, residual, "sparse-lu"


def _raise_if_violated(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray], prefix: str) -> None:
    values, instants = trajectory.peaks([QUANTITY_ORDER[q] for q in limits])
    for (q, limit), value, at in zip(limits.items(), values, instants):
        ratio = np.abs(value) / limit
        j = int(np.argmax(ratio))
        if ratio[j] > 1 + LIMIT_TOLERANCE:
            raise InfeasibleProblem(
                f"enforce_limits: {prefix} joint {j} reaches |{q}| {abs(value[j]):.6g} > {limit[j]:.6g} at t={at[j]:.6g}; "
                "lengthen the times, leave boundary values free (null), or use time_scaling"
            )


_STDOUT_LOCK = threading.Lock()


@contextlib.contextmanager
def _silenced_stdout():
    """Send file descriptor 1 to /dev/null: qpOASES prints a licence banner from C++ per instance."""
    with _STDOUT_LOCK:
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


@lru_cache(maxsize=32)
def _conic(free: int, constraints: int):
    """A cached CasADi qpOASES conic for a dense QP with `free` unknowns and `constraints` rows."""
    import casadi

    with _silenced_stdout():
        return casadi.conic(
            "limits_qp",
            "qpoases",
            {"h": casadi.Sparsity.dense(free, free), "a": casadi.Sparsity.dense(constraints, free)},
            {"printLevel": "none", "error_on_fail": False, "CPUtime": CAPS.qp_max_wall_time_s, "nWSR": 100000},
        )


def _solve_small_qp(backend: str, hessian, gradient, a, lower, upper) -> np.ndarray:
    """min 1/2 z'Hz + g'z s.t. lower <= a z <= upper. Raises InfeasibleProblem / SolverTimeout."""
    if backend == "qpoases":
        solver = _conic(hessian.shape[0], a.shape[0])
        result = solver(h=hessian, g=gradient, a=a, lba=lower, uba=upper)
        stats = solver.stats()
        if not stats.get("success", False):
            status = str(stats.get("return_status", "unknown"))
            if "time" in status.lower() or "cpu" in status.lower():
                raise SolverTimeout(f"enforce_limits: qpOASES ran out of its {CAPS.qp_max_wall_time_s} s budget")
            raise InfeasibleProblem(f"enforce_limits: no motion through the given knots and times meets the limits (qpOASES: {status})")
        return np.asarray(result["x"]).ravel()
    import qpsolvers

    problem = qpsolvers.Problem(
        sparse.csc_matrix(hessian), gradient, sparse.csc_matrix(np.vstack([a, -a])), np.concatenate([upper, -lower])
    )
    # osqp 1.x announces a future default of raise_error (we check `found`) and prints "Polishing not
    # needed" from C whatever `verbose` says
    with warnings.catch_warnings(), _silenced_stdout():
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        solution = qpsolvers.solve_problem(
            problem, solver="osqp", verbose=False, eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000, time_limit=CAPS.qp_max_wall_time_s
        )
    if not solution.found or solution.x is None:
        raise InfeasibleProblem("enforce_limits: no motion through the given knots and times meets the limits (OSQP found none)")
    return np.asarray(solution.x, dtype=float)


_warm = False


def warm_up() -> None:
    """Load the CasADi qpOASES plugin and OSQP once (20-35 ms on first use), not per request."""
    global _warm
    if _warm:
        return
    _solve_small_qp("qpoases", np.eye(1), np.zeros(1), np.ones((1, 1)), np.array([-1.0]), np.array([1.0]))
    _solve_small_qp("osqp", np.eye(1), np.zeros(1), np.ones((1, 1)), np.array([1.0]), np.array([2.0]))  # active bound: OSQP polishes quietly
    _warm = True
