"""CoefficientSpace: the linear conditions of a piecewise polynomial with fixed breaks, and its QPs.

A family records its conditions (``condition``, ``match``, ``through_knots``) and calls ``solve`` or
``solve_with_limits``. The calls record blocks of rows (planner.qp.blocks) and their values; the rows'
interval-independent structure is looked up in the structure cache under a key derived from the recorded
calls, so a family never names its structure and never reuses another's rows.
"""

from __future__ import annotations

import math
import operator
import time
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidProblem, SolverFailure
from ..limits import DERIVATIVE_NAMES
from ..trajectory import PiecewisePolynomial
from . import limits_qp
from .banded import solve_coefficient_system
from .blocks import MATCH, PARAMETER, VALUE, Block, Layout
from .dense import DENSE_LIMIT, solve_dense
from .structure import STRUCTURES, Structure
from .tables import gram

if TYPE_CHECKING:
    import scipy.sparse

CONDITION_TOLERANCE = 1e-8  # relative: the largest miss of a given value by the solved motion (see check_conditions)
PATHS = ("auto", "dense", "knot_states", "coefficients")
"""The square solves (planner.qp): 'auto' takes dense up to DENSE_LIMIT unknowns, else knot_states where it
applies (a spline through its knots of odd degree 2p+1 with continuity 1..p), else coefficients."""
ENDS = {"start": 0, "end": 1}
"""A segment end by name, and its normalized time tau."""
KNOTS = 3
"""The kind of a through_knots entry in the record (beside VALUE, PARAMETER, MATCH)."""
_ENTRY_SIZE = {VALUE: 4, PARAMETER: 4, MATCH: 6, KNOTS: 2}


def _end_error(field: str, at) -> ValueError:
    return ValueError(f"{field} must be 'start' or 'end', not {at!r}")


def _segments_key(segment):
    """The key of a segment argument: an int as itself, an array of segments (k,) by its int64 bytes (from
    which _segments_of_key rebuilds it)."""
    if isinstance(segment, (int, np.integer)):
        return int(segment)
    segments = np.asarray(segment, dtype=int)
    if segments.ndim > 1:
        raise ValueError(f"segments must be an int or a 1-D array of ints, not shape {segments.shape}")
    return segments.tobytes()


def _segments_of_key(key) -> np.ndarray:
    """(k,) the segments of a key of _segments_key."""
    return np.atleast_1d(np.asarray(key, dtype=int)) if isinstance(key, int) else np.frombuffer(key, dtype=int)


class CoefficientSpace:
    """Linear conditions on the coefficients of a piecewise polynomial with fixed breaks.

    breaks: (m+1,) times [s]; degrees: one degree for every segment, or (m,) per segment; dof: number of
    joints (right-hand-side columns: one factorization serves every joint). Unknowns: the normalized
    coefficients, segment-major (x[offset_i + k] = c_{i,k}, q_i(tau) = sum_k c_{i,k} tau^k).

    Structure key: (degrees, m, then the fields of every recorded call in order): (VALUE or PARAMETER,
    segment(s), tau, order) for ``condition``, (MATCH, segment(s), tau, other segment(s), other tau, order)
    for ``match``, (KNOTS, continuity) for ``through_knots`` (whose blocks follow from it and the layout);
    each kind has a fixed number of fields, so the flat tuple is unambiguous. Segments are keyed by value:
    an int as itself, an array by its int64 bytes. So the key holds every field of every block (kinds,
    segment arrays, taus, orders, the knots flag) and the layout, and nothing else: equal keys mean equal
    rows. Values (positions, velocities, ...), dof and the intervals h are not part of it.
    """

    def __init__(self, breaks: np.ndarray, degrees, dof: int):
        self.breaks = np.asarray(breaks, dtype=float)
        self.h = self.breaks[1:] - self.breaks[:-1]
        self.dof = dof
        self._degrees = degrees
        if isinstance(degrees, (int, np.integer)):
            self._degrees_key = int(degrees)
        elif isinstance(degrees, (list, tuple)):
            self._degrees_key = tuple(degrees)
        else:
            self._degrees_key = np.asarray(degrees, dtype=int).tobytes()
        self._recorded: list = []  # the structure key's entries of the calls, flat (see _entries), from which the blocks are built
        self._values: list = []
        self._knots = None
        self._structure: Structure | None = None
        self._layout: Layout | None = None
        self._dense_conditions = (
            None  # (value rows (count, n), their right-hand sides and residuals (count, dof), the largest residual) of a dense solve
        )
        self._starts_exact = False  # the knot-state path: q(t_i) at tau = 0 is the knot position itself

    # ----- the layout -----
    @property
    def layout(self) -> Layout:
        if self._layout is None:
            self._layout = self._structure.layout if self._structure is not None else Layout(self._degrees, self.h.size)
        return self._layout

    degrees = property(lambda self: self.layout.degrees, doc="(m,) degree of each segment.")
    width = property(lambda self: self.layout.width, doc="Largest degree + 1.")
    offsets = property(lambda self: self.layout.offsets, doc="(m,) first unknown of each segment.")
    n_vars = property(lambda self: self.layout.n_vars, doc="Number of coefficients (unknowns).")
    uniform = property(lambda self: self.layout.uniform, doc="True when every segment has the same degree.")

    # ----- recording conditions -----
    def condition(self, *, segment, at: str, derivative: int, value) -> None:
        """d^derivative q / dt^derivative at the start or end (at) of segment equals value: (k, dof), (dof,)
        or a number for every joint (array-like, units/s^derivative); value None: a free parameter of the QP.
        segment: an int, or (k,) ints for k rows at once.

        The row is multiplied by h^derivative, which keeps every entry O(1) in normalized time."""
        try:
            tau = ENDS[at]
        except (KeyError, TypeError):
            raise _end_error("at", at) from None
        if self._structure is not None:
            raise ValueError("conditions must be recorded before the first solve of a CoefficientSpace")
        key = segment if type(segment) is int else _segments_key(segment)
        derivative = operator.index(derivative)
        if value is None:
            self._recorded += (PARAMETER, key, tau, derivative)
        else:
            self._recorded += (VALUE, key, tau, derivative)
            self._values.append(value)

    def match(self, *, segment, at: str, to_segment, to_at: str, derivative: int) -> None:
        """d^derivative q / dt^derivative at the `at` end of segment equals that at the `to_at` end of
        to_segment: continuity (segment i's end to segment i+1's start) or wrap-around (the last segment's end
        to the first one's start). segment, to_segment: ints or (k,) ints.

        The row is multiplied by min(h_segment, h_to_segment)^derivative."""
        try:
            tau = ENDS[at]
        except (KeyError, TypeError):
            raise _end_error("at", at) from None
        try:
            to_tau = ENDS[to_at]
        except (KeyError, TypeError):
            raise _end_error("to_at", to_at) from None
        if self._structure is not None:
            raise ValueError("conditions must be recorded before the first solve of a CoefficientSpace")
        self._recorded += (MATCH, _segments_key(segment), tau, _segments_key(to_segment), to_tau, operator.index(derivative))

    def through_knots(self, positions: np.ndarray, continuity: int) -> None:
        """A spline through its knots: every segment starts and ends at the positions (m+1, dof) of its
        knots, and derivatives 1..continuity are continuous at the interior knots.

        The same rows as condition(segment=all, at="start", derivative=0, value=positions[:-1]), the same at
        "end" with positions[1:], and match(segment=all[:-1], at="end", to_segment=all[1:], to_at="start",
        derivative=r) for r = 1..continuity; marked so that, for uniform odd degree 2p+1 and continuity >= p,
        the knot-state path can satisfy them identically."""
        if self._structure is not None:
            raise ValueError("conditions must be recorded before the first solve of a CoefficientSpace")
        self._recorded += (KNOTS, operator.index(continuity))
        self._knots = positions
        self._values += (positions[:-1], positions[1:])

    def _entries(self):
        """The recorded calls, one tuple each, from the flat record: each kind is followed by a fixed number of
        fields, (kind, segments, tau, order) for VALUE and PARAMETER, (MATCH, segments, tau, other segments,
        other tau, order), (KNOTS, continuity), so the flat record is unambiguous."""
        recorded, at = self._recorded, 0
        while at < len(recorded):
            size = _ENTRY_SIZE[recorded[at]]
            yield tuple(recorded[at : at + size])
            at += size

    def _blocks(self, layout: Layout) -> list[Block]:
        """The blocks of the recorded calls (built on a cache miss only)."""
        blocks = []
        for entry in self._entries():
            if entry[0] == KNOTS:
                segments = layout.segments
                blocks += [Block(VALUE, segments, 0, segments, 0, 0, True), Block(VALUE, segments, 1, segments, 1, 0, True)]
                blocks += [Block(MATCH, segments[:-1], 1, segments[1:], 0, r, True) for r in range(1, entry[1] + 1)]
                continue
            if entry[0] == MATCH:
                kind, left, tau, right, to_tau, order = entry
                left, right = _segments_of_key(left), _segments_of_key(right)
            else:
                kind, left, tau, order = entry
                left = right = _segments_of_key(left)
                to_tau = tau
            for segments in (left, right):
                if segments.size and not (0 <= segments.min() and segments.max() < layout.m):
                    raise ValueError(f"segments must be in 0..{layout.m - 1}, not {segments.tolist()}")
            blocks.append(Block(kind, left, tau, right, to_tau, order, False))
        return blocks

    def structure(self) -> Structure:
        """The interval-independent structure of the recorded conditions, from the cache or built (and cached)."""
        structure = self._structure
        if structure is None:
            key = (self._degrees_key, self.h.size, *self._recorded)
            structure = STRUCTURES.get(key)
            if structure is None:
                structure = Structure(self.layout, self._blocks(self.layout))
                STRUCTURES.put(key, structure)
            self._structure, self._layout = structure, structure.layout
        return structure

    # ----- the square solve -----
    def _right_hand_sides(self, structure: Structure) -> np.ndarray:
        """(n_rows, dof + free): the values, scaled by h^order, then a unit column per free parameter."""
        right = np.zeros((structure.n_rows, self.dof + structure.free.size))
        if self._values:
            values = structure.write_values(self._values, np.empty((structure.value_rows.size, self.dof)))
            right[structure.value_rows, : self.dof] = values * (self.h[structure.value_segment] ** structure.value_order)[:, None]
        if structure.free.size:
            right[structure.free, self.dof + np.arange(structure.free.size)] = 1.0
        return right

    def coefficient_system(self):
        """The full coefficient system: (n_rows, entry rows, entry cols, entry values, right-hand sides
        (n_rows, dof), parameter rows (n_rows,) bool)."""
        structure = self.structure()
        rows, cols, _, _ = structure.entries()
        return structure.n_rows, rows, cols, structure.matrix_entries(self.h), self._right_hand_sides(structure)[:, : self.dof], structure.parameter

    def _path(self, path: str, structure: Structure) -> str:
        """The square solve to take: path itself, or the automatic choice for 'auto' (see PATHS)."""
        if path == "auto":
            if structure.layout.n_vars <= DENSE_LIMIT:
                return "dense"
            return "knot_states" if structure.knot_states() is not None else "coefficients"
        if path not in PATHS:
            raise ValueError(f"path must be one of {', '.join(PATHS)}, not {path!r}")
        if path == "knot_states" and structure.knot_states() is None:
            raise ValueError("path 'knot_states' needs a spline through its knots (through_knots) of uniform odd degree 2p+1 with continuity >= p")
        return path

    def _solution(self, path: str) -> tuple[np.ndarray, str, int]:
        """Coefficients (m, dof + free, width), zero-padded, of X0 (the first dof columns) and N; backend; free."""
        structure = self.structure()
        if structure.n_rows != structure.layout.n_vars:
            raise SolverFailure(f"internal: {structure.n_rows} conditions for {structure.layout.n_vars} coefficients")
        free = structure.free.size
        path = self._path(path, structure)
        self._dense_conditions, self._starts_exact = None, False
        if path == "knot_states":
            coefficients, backend = structure.knot_states().solve(self.h, self._knots, self._values, free)
            self._starts_exact = True  # each segment's first coefficient is its knot position, copied
            return coefficients, backend, free
        if path == "dense":
            coefficients, self._dense_conditions = solve_dense(structure, self.h, self._values, self.dof)
            return coefficients, "dense-lu", free
        rows, cols, _, _ = structure.entries()
        x, backend = solve_coefficient_system(structure.n_rows, rows, cols, structure.matrix_entries(self.h), self._right_hand_sides(structure))
        return structure.layout.padded(x), backend, free

    def basis(self, path: str = "auto") -> tuple[np.ndarray, np.ndarray, str]:
        """Null-space form of the conditions: X0 (n_vars, dof), N (n_vars, f) with x = X0 + N z; backend."""
        coefficients, backend, _ = self._solution(path)
        x = self.layout.stacked(coefficients)
        return x[:, : self.dof], x[:, self.dof :], backend

    # ----- the cost -----
    def cost_matrix(self, order: int) -> scipy.sparse.csr_matrix:
        """Block-diagonal H (n_vars, n_vars) with sum_i int (d^order q_i/dt^order)^2 dt = x^T H x."""
        import scipy.sparse as sparse  # here, not at `import planner` (~0.1 s): only the cost's paths need it

        blocks = [gram(int(d), order) * h ** (1 - 2 * order) for d, h in zip(self.degrees, self.h)]
        return sparse.block_diag(blocks, format="csr")

    def cost_times(self, x: np.ndarray, order: int) -> np.ndarray:
        """H @ x for the cost matrix H of cost_matrix(order), x (n_vars, columns)."""
        if not self.uniform:
            return self.cost_matrix(order) @ x
        m, width = self.h.size, self.width
        blocks = x.reshape(m, width, x.shape[1])
        return (np.einsum("kl,mlc->mkc", gram(width - 1, order), blocks) * (self.h ** (1 - 2 * order))[:, None, None]).reshape(x.shape)

    def trajectory(self, x: np.ndarray) -> PiecewisePolynomial:
        """PiecewisePolynomial from the stacked coefficients x (n_vars, dof)."""
        return PiecewisePolynomial(self.breaks, self.layout.padded(x).copy(), None if self.uniform else self.degrees)

    # ----- the QPs -----
    def solve(self, cost_order: int, path: str = "auto") -> tuple[PiecewisePolynomial, dict]:
        """Equality-constrained QP: min sum int (q^(cost_order))^2 dt over the conditions, by null-space
        elimination through one square solve (path: one of PATHS). Returns the trajectory and
        {"backend", "solve_time_s"}."""
        started = time.perf_counter()
        coefficients, backend, free = self._solution(path)
        layout = self._layout
        if free:
            x = layout.stacked(coefficients)
            x0, null = x[:, : self.dof], x[:, self.dof :]
            trajectory = self.trajectory(x0 + null @ self._reduced_minimizer(x0, null, cost_order))
            backend += "+reduced-kkt"
            self.check_conditions(trajectory)
        else:
            trajectory = PiecewisePolynomial(self.breaks, np.ascontiguousarray(coefficients), None if layout.uniform else layout.degrees)
            self.check_conditions(trajectory, solved=True)
        return trajectory, {"backend": backend, "solve_time_s": time.perf_counter() - started}

    def solve_with_limits(
        self, cost_order: int, limits: dict[str, np.ndarray], backend: str, path: str = "auto", position: np.ndarray | None = None
    ) -> tuple[PiecewisePolynomial, dict]:
        """The QP of solve() with |q^(r)| <= limit_r and min <= q <= max everywhere
        (planner.qp.limits_qp.solve_with_limits): limits {quantity: (dof,)} in units/s^r, position (2, dof)
        [min; max] bounds or None, backend 'qpoases' or 'osqp', path the basis' square solve."""
        return limits_qp.solve_with_limits(self, cost_order, limits, backend, path, position)

    @property
    def knot_positions(self) -> np.ndarray | None:
        """(m+1, dof) the positions given to through_knots (every segment starts and ends at them), or None."""
        return self._knots

    def _reduced_minimizer(self, x0: np.ndarray, null: np.ndarray, cost_order: int) -> np.ndarray:
        hn = self.cost_times(null, cost_order)
        reduced = null.T @ hn
        linear = hn.T @ x0
        singular = np.linalg.svd(reduced, compute_uv=False)  # np.linalg.cond without its wrapper: s_max / s_min, infinite for s_min = 0
        if not singular[-1] > 0 or singular[0] / singular[-1] > 1e12:
            raise InvalidProblem(
                f"the cost (order {cost_order} derivative) does not determine the free boundary values; "
                "choose a higher-order cost or fix more boundary values"
            )
        return np.linalg.solve(reduced, -linear)

    # ----- the check of the solved motion -----
    def check_conditions(self, trajectory: PiecewisePolynomial, solved: bool = False) -> None:
        """Raise SolverFailure (ill-conditioned) when the solved motion misses a given value (a knot position
        at either end of its segments, a boundary velocity or acceleration) by more than CONDITION_TOLERANCE
        of the largest given value, both in the normalized time of their segment (a derivative of order r
        times h^r: position units). Reads the trajectory's derivative table (which every caller evaluates
        anyway): values at tau = 0 are its first power, at tau = 1 the sum of its powers, whole blocks of
        (segments, joints) at a time; on the dense path, its value rows times the coefficients (solved: the
        trajectory is that solve's own X0, whose residuals it has). Non-finite numbers are left to the
        finiteness checks, which say that they overflow."""
        if self._dense_conditions is not None:  # the dense path: its value rows times the coefficients (m, dof, width)
            rows, given, residual, bound = self._dense_conditions  # bound: the solve's largest |residual| over every row
            if not solved:
                residual = rows.dot(trajectory.coefficients.transpose(0, 2, 1).reshape(rows.shape[1], self.dof))
                residual -= given
            if not residual.size:
                return
            if solved and bound <= CONDITION_TOLERANCE * max(abs(float(given.flat[0])), abs(float(given.flat[-1]))):
                return  # every residual within the tolerance of two given values, so of the largest: no reduction to run
            scale = float(max(given.max(), -given.min()))  # no temporaries
            if solved and bound <= CONDITION_TOLERANCE * scale:  # every residual within, so the value rows' too
                return
            worst = float(max(residual.max(), -residual.min()))
            if worst <= CONDITION_TOLERANCE * scale or not (math.isfinite(worst) and math.isfinite(scale)):
                return
        structure = self._structure
        stack = trajectory._powers_first()  # (power, order, segment, joint)
        n = stack.shape[0]
        checked = []  # (block, misses (k, dof) or broadcastable) of the VALUE blocks
        knots = self._knots  # through_knots' positions (m+1, dof): their largest magnitude, once
        worst, scale = 0.0, 0.0 if knots is None else float(max(knots.max(), -knots.min()))
        for b, values in zip(structure.value_blocks, self._values):
            if b.knots and b.tau_left == 0 and self._starts_exact:
                continue
            if b.order >= n:
                got = 0.0
            else:
                part = stack[:, b.order] if b.left is structure.layout.segments else stack[:, b.order, b.left]
                got = part[0] if b.tau_left == 0 else np.add.reduce(part, axis=0)  # (k, dof)
            misses = np.subtract(got, values)
            if b.order:  # in normalized time: times h^order, per row
                weight = (self.h[b.left] ** b.order)[:, None]
                misses = misses * weight
                values = np.multiply(values, weight)
            if not b.knots:  # the positions of through_knots are in `scale` already
                scale = max(scale, float(np.abs(values).max()))
            worst = max(worst, float(max(np.max(misses), -np.min(misses))))
            checked.append((b, misses))
        if worst <= CONDITION_TOLERANCE * scale or not (np.isfinite(worst) and np.isfinite(scale)):
            return
        b, misses = max(checked, key=lambda entry: float(np.abs(entry[1]).max()))
        misses = np.broadcast_to(misses, (b.left.size, self.dof))
        row, joint = np.unravel_index(int(np.abs(misses).argmax()), misses.shape)
        segment = int(b.left[row])
        at = float(self.breaks[segment + b.tau_left])
        quantity = DERIVATIVE_NAMES[b.order] if b.order < len(DERIVATIVE_NAMES) else f"derivative {b.order}"
        h = self.h
        if h.size > 1:
            ratios = np.maximum(h[1:] / h[:-1], h[:-1] / h[1:])
            i = int(ratios.argmax())
            spacing = (
                f"neighbouring knot intervals differ by up to a factor {float(ratios[i]):.3g} (times[{i}]..times[{i + 2}]): "
                "keep them within a factor of about 1e3 (add knots in the long intervals)"
            )
        else:
            spacing = "the boundary values are out of proportion to the positions and the duration: rescale the units"
        raise SolverFailure(
            f"the problem is ill-conditioned: the solved motion misses its {quantity} at t={at:.9g} (joint {joint}) by "
            f"{abs(float(misses[row, joint])) / max(h[segment] ** b.order, 1e-300):.3g}, {abs(float(misses[row, joint])) / scale:.2g} of the largest given value "
            f"(tolerance {CONDITION_TOLERANCE:g}); {spacing}",
            loc=("times",),
        )
