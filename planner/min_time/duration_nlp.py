"""The segment-duration NLP of ``optimized_durations``: built once per structure from the family's own conditions.

A family's coefficients are linear in its knot data for fixed durations: it records its conditions on a
``planner.qp.CoefficientSpace`` (``condition``, ``match``, ``through_knots``). ``record_conditions``
runs the family's own ``solve`` on a ``ConditionRecord`` (a CoefficientSpace that keeps the calls and stops
at the solve), so the rows here are the family's rows, never a second copy of them.

The NLP, in the normalized units of planner.min_time.normalization (positions (q - q0) / 2^e_j, time / 2^e):

- variables: the segment durations h (m,) (bounded), the stacked normalized coefficients X (n_vars, dof)
  (x[offset_i + k, j] = c_{i,k,j}, q_ij(tau) = sum_k c_{i,k,j} tau^k) and, where the family leaves boundary
  values free for its cost to choose, the multipliers of that choice;
- equalities: the family's rows with h symbolic: a value row sum w x = value h^r, a continuity row
  (sum w_l x_l) (h_r / h_l)^(r/2) = (sum w_r x_r) (h_l / h_r)^(r/2) (both sides divided by (h_l h_r)^(r/2):
  O(1) whatever the spacing); where the family has free values (via_points' null boundary values), the
  stationarity of its cost sum_i h_i^(1-2c) x_i' G_c x_i (the planner's own choice of them), scaled per
  segment by h_i^(2c-1);
- with ``free_knot_states`` the continuity rows above order p (p = 1 for degree 3 and 4, 2 for degree 5) are
  left out and the free values are not tied to the cost: the interior knot derivatives 1..p (and any free
  boundary value) become variables, a C1 cubic or C2 quintic Hermite spline;
- inequalities: |q^(r)| <= limit_r (1 - BOUND_MARGIN), and min <= q <= max with position bounds (limits.position or
  the robot's), at collocation points of every segment, joint and limited quantity: both ends, d - r evenly spaced interior points, and movable points (parameters) that the exchange
  method (``optimize``) puts at the exact critical points of the last MEMORY answers;
- bounds: each duration within a factor H_RANGE of the start's;
- objective: sum h, plus ``weight`` times the family's cost relative to the start's (smoothness).

No CasADi expression is built per request: a structure (the recorded calls' kinds, segments, ends and
orders, the degrees, the joint count, the limited quantities, free_knot_states, smoothness) maps to one
``DurationNLP`` (SX graph, IPOPT instance, iteration callback), cached per thread (an IPOPT instance and its
callback hold per-solve state). Values, limits, the movable taus and the bounds are its call arguments.
``BUILDS`` counts the graphs built.

The deadline holds by prediction: nothing starts that would end past it by its predicted cost: the build
(BUILD_SECONDS_PER_ROW per row), an IPOPT iteration (the longest one of the solve so far, by the iteration
callback), an answer's verification (the costliest one so far; each solve ends that long before the deadline).
"""

from __future__ import annotations

import threading
import time
import types
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sparse

from ..families import FAMILIES
from ..qp import CoefficientSpace, gram
from ..qp.blocks import MATCH, PARAMETER, VALUE
from ..qp.tables import falling

NLP_CACHE_SIZE = 16
"""Structures kept per thread, the least recently used dropped first."""
BOUND_MARGIN = 1e-7
"""The NLP bounds each limited quantity at limit (1 - BOUND_MARGIN): IPOPT's answer then meets the limits by
the exact check, not only at its own tolerance; it costs ~1e-7 of the duration."""
IPOPT_TOLERANCE = 1e-9
WARM_SOLVER = True
"""Re-solves (after the exchange moved the collocation points) start from the last answer and its multipliers with
IPOPT's warm-start options: 35 % fewer iterations on the 2-joint splines, the same on the 7 x 20 one."""
WARM_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-8,
    "ipopt.warm_start_slack_bound_push": 1e-8,
    "ipopt.warm_start_mult_bound_push": 1e-8,
}

STOPPED = "User_Requested_Stop"
"""IPOPT's status when the iteration callback stopped it (wall time or max_iterations)."""


class _Recorded(Exception):  # noqa: N818 (a control-flow signal, not an error)
    def __init__(self, record: ConditionRecord, cost_order: int, limited: bool):
        super().__init__("recorded")
        self.record, self.cost_order, self.limited = record, cost_order, limited


class ConditionRecord(CoefficientSpace):
    """A CoefficientSpace that keeps the family's calls and stops at its solve (raising _Recorded).

    calls: [(kind, arguments)] in order, kind 'condition', 'match' or 'through_knots' (the values of the
    VALUE blocks stay where the space itself keeps them, in their order)."""

    def __init__(self, breaks, degrees, dof: int):
        super().__init__(breaks, degrees, dof)
        self.calls: list[tuple[str, dict]] = []

    def condition(self, *, segment, at: str, derivative: int, value) -> None:
        super().condition(segment=segment, at=at, derivative=derivative, value=value)
        self.calls.append(("condition", {"segment": segment, "at": at, "derivative": derivative, "value": value}))

    def match(self, *, segment, at: str, to_segment, to_at: str, derivative: int) -> None:
        super().match(segment=segment, at=at, to_segment=to_segment, to_at=to_at, derivative=derivative)
        self.calls.append(("match", {"segment": segment, "at": at, "to_segment": to_segment, "to_at": to_at, "derivative": derivative}))

    def through_knots(self, positions: np.ndarray, continuity: int) -> None:
        super().through_knots(positions, continuity)
        self.calls.append(("through_knots", {"positions": positions, "continuity": continuity}))

    def solve(self, cost_order: int, path: str = "auto"):
        raise _Recorded(self, cost_order, limited=False)

    def solve_with_limits(self, cost_order: int, limits, backend: str, path: str = "auto", **options):
        raise _Recorded(self, cost_order, limited=True)


@dataclass
class FamilyConditions:
    """A family's recorded conditions on some breaks: the record, its cost order, and whether its solve is a
    limit QP (enforce_limits: not linear in the knot data, so not this NLP's)."""

    record: ConditionRecord
    cost_order: int
    limited: bool

    def call_key(self) -> tuple:
        """The calls' kinds, segments, ends, orders and free values (not the values): the structure's part."""
        key = []
        for kind, arguments in self.record.calls:
            if kind == "through_knots":
                key.append((kind, int(arguments["continuity"])))
            elif kind == "match":
                key.append(
                    (
                        kind,
                        _segments(arguments["segment"]),
                        arguments["at"],
                        _segments(arguments["to_segment"]),
                        arguments["to_at"],
                        int(arguments["derivative"]),
                    )
                )
            else:
                key.append((kind, _segments(arguments["segment"]), arguments["at"], int(arguments["derivative"]), arguments["value"] is None))
        return tuple(key)


def _segments(segment):
    return int(segment) if isinstance(segment, (int, np.integer)) else np.asarray(segment, dtype=int).tobytes()


_RECORDING_SOLVES: dict = {}


def _recording_solve(family):
    """The family's solve with ``CoefficientSpace`` resolved to ConditionRecord: the same code object on a copy
    of its module's globals (the family module itself is untouched, so other threads are unaffected), or None
    when the family's solve does not build its space itself."""
    solve = _RECORDING_SOLVES.get(family.name)
    if solve is None:
        original = family.solve
        if not isinstance(original, types.FunctionType) or "CoefficientSpace" not in original.__code__.co_names:
            return None
        namespace = {**original.__globals__, "CoefficientSpace": ConditionRecord}
        solve = types.FunctionType(original.__code__, namespace, original.__name__, original.__defaults__, original.__closure__)
        _RECORDING_SOLVES[family.name] = solve
    return solve


def record_conditions(problem) -> FamilyConditions | None:
    """The conditions the problem's family records on its knot times, or None when it records none (its solve
    does not go through a CoefficientSpace of its own)."""
    solve = _recording_solve(FAMILIES[problem.method])
    if solve is None:
        return None
    try:
        solve(problem)
    except _Recorded as recorded:
        return FamilyConditions(recorded.record, recorded.cost_order, recorded.limited)
    return None


def continuity_order(structure, free_knot_states: bool) -> int | None:
    """The order of continuity at the interior knots of the family's rows (kept rows when free), or None for one segment."""
    layout = structure.layout
    if layout.m < 2:
        return None
    orders = {b.order for b in structure.blocks if b.kind == MATCH and b.knots}
    top = max(orders, default=0)
    return min(top, hermite_order(layout)) if free_knot_states else top


def hermite_order(layout) -> int:
    """p: the knot derivatives 1..p that stay continuous with free_knot_states (1 for degree 3 or 4, 2 for 5)."""
    return max(1, (int(layout.degrees.max()) - 1) // 2)


def kept_blocks(structure, free_knot_states: bool) -> list:
    """The blocks the NLP keeps as equalities or freedom: all, or without the continuity above order p."""
    if not free_knot_states:
        return list(structure.blocks)
    p = hermite_order(structure.layout)
    return [b for b in structure.blocks if not (b.kind == MATCH and b.order > p)]


# ----- the symbolic problem -----
@dataclass
class Collocation:
    """Where the limit rows of the NLP sit: per row its quantity index, joint, segment and (fixed) tau, and for the
    movable rows their slot in the taus parameter."""

    quantity: np.ndarray  # (rows,) index into quantities
    joint: np.ndarray
    segment: np.ndarray
    movable: np.ndarray  # (rows,) bool
    slots: dict = field(default_factory=dict)  # quantity index -> (segments, joints, K) slot indices into the taus parameter


def fixed_taus(degree: int, order: int) -> np.ndarray:
    """Collocation taus of a quantity of order r on a segment of this degree: both ends, and d - r evenly
    spaced interior points where the derivative is of degree 2 or more (its extremes can be interior)."""
    interior = degree - order if degree - order >= 2 else 0
    return np.linspace(0.0, 1.0, interior + 2)


def critical_count(degrees: np.ndarray, order: int) -> int:
    """Interior critical points of a quantity of order r per segment and joint at most: d - r - 1."""
    return max(0, int(degrees.max()) - order - 1)


def movable_count(degrees: np.ndarray, order: int) -> int:
    """Movable points per segment and joint for a quantity of order r: the critical points of the last MEMORY answers."""
    return MEMORY * critical_count(degrees, order)


class DurationNLP:
    """The cached NLP of one structure (see the module docstring).

    quantities: the limited quantities' orders in the order of their bounds, e.g. (1, 2) or (0, 1, 2, 3) with
    position bounds; kkt: whether the family's free values are tied to its cost."""

    def __init__(self, structure, dof: int, cost_order: int, quantities: tuple, free_knot_states: bool, smoothness: bool):
        import casadi as ca

        started = time.perf_counter()
        layout = structure.layout
        self.layout, self.dof, self.m = layout, dof, layout.m
        self.quantities, self.free_knot_states, self.smoothness = tuple(quantities), free_knot_states, smoothness
        blocks = kept_blocks(structure, free_knot_states)
        self.kkt = (not free_knot_states) and any(b.kind == PARAMETER for b in blocks)
        m, n_vars, degrees = layout.m, layout.n_vars, layout.degrees
        h = ca.SX.sym("h", m)
        x = ca.SX.sym("x", n_vars, dof)
        value_count = structure.value_rows.size
        values = ca.SX.sym("values", value_count, dof)
        # equalities: the family's rows
        rows, at = [], 0
        value_at = {id(b): None for b in structure.blocks}
        offset = 0
        for b in structure.blocks:
            if b.kind == VALUE:
                value_at[id(b)] = offset
                offset += b.left.size
        for b in blocks:
            if b.kind == PARAMETER:
                continue
            k = b.left.size
            left = _row_matrix(layout, b.left, b.tau_left, b.order)
            if b.kind == VALUE:
                start = value_at[id(b)]
                power = h[b.left.tolist()] ** b.order if b.order else ca.DM.ones(k)
                rows.append(ca.mtimes(left, x) - values[start : start + k, :] * ca.repmat(power, 1, dof))
            else:
                right = _row_matrix(layout, b.right, b.tau_right, b.order)
                if b.order:
                    ratio = ca.sqrt(h[b.right.tolist()] / h[b.left.tolist()]) ** b.order
                    rows.append(ca.mtimes(left, x) * ca.repmat(ratio, 1, dof) - ca.mtimes(right, x) * ca.repmat(1 / ratio, 1, dof))
                else:
                    rows.append(ca.mtimes(left, x) - ca.mtimes(right, x))
            at += k
        equalities = ca.vertcat(*rows) if rows else ca.SX(0, dof)
        self.n_equalities = int(equalities.shape[0])
        variables = [h, ca.vec(x)]
        g = [ca.vec(equalities)]
        cost_scale = ca.SX.sym("cost_scale")  # multipliers in units of the start's mean h^(1-2c)
        segment_of_var = np.repeat(np.arange(m), degrees + 1)
        if self.kkt:
            multipliers = ca.SX.sym("multipliers", self.n_equalities, dof)
            variables.append(ca.vec(multipliers))
            cost = _cost(ca, layout, h, x, cost_order)
            stationarity = []
            scale = ca.vertcat(*[h[int(i)] ** (2 * cost_order - 1) for i in segment_of_var])
            for j in range(dof):
                lagrangian = cost[j] + cost_scale * ca.dot(multipliers[:, j], equalities[:, j])
                stationarity.append(ca.gradient(lagrangian, x[:, j]) * scale)
            g.append(ca.vertcat(*stationarity))
        self.n_stationarity = n_vars * dof if self.kkt else 0
        # the limit rows
        taus_parts, quantity, joint, segment, movable, slots = [], [], [], [], [], {}
        slot_count = 0
        limit_rows = []
        for qi, order in enumerate(self.quantities):
            count = movable_count(degrees, order)
            slot_index = np.arange(slot_count, slot_count + m * dof * count).reshape(m, dof, count)
            slots[qi] = slot_index
            slot_count += m * dof * count
            taus = ca.SX.sym(f"taus_{order}", m * dof * count)
            taus_parts.append(taus)
            for i in range(m):
                d = int(degrees[i])
                if order > d:
                    continue
                begin = int(layout.offsets[i])
                segment_x = x[begin : begin + d + 1, :]
                scale = 1 / h[i] ** order if order else 1
                fixed = fixed_taus(d, order)
                weights = falling(np.arange(d + 1), order)[None, :] * fixed[:, None] ** np.maximum(np.arange(d + 1) - order, 0)[None, :]
                limit_rows.append(ca.vec(ca.mtimes(ca.DM(weights), segment_x) * scale))
                quantity += [qi] * (fixed.size * dof)
                joint += np.repeat(np.arange(dof), fixed.size).tolist()
                segment += [i] * (fixed.size * dof)
                movable += [False] * (fixed.size * dof)
                for j in range(dof):
                    for s in range(count):
                        tau = taus[(i * dof + j) * count + s]
                        row = ca.vertcat(*[falling(np.array([k]), order)[0] * tau ** max(k - order, 0) for k in range(d + 1)])
                        limit_rows.append(ca.dot(row, segment_x[:, j]) * scale)
                        quantity.append(qi)
                        joint.append(j)
                        segment.append(i)
                        movable.append(True)
        g.append(ca.vertcat(*limit_rows))
        self.collocation = Collocation(
            np.array(quantity, dtype=int), np.array(joint, dtype=int), np.array(segment, dtype=int), np.array(movable), slots
        )
        self.n_taus = slot_count
        weight = ca.SX.sym("weight")
        objective = ca.sum1(h)
        if smoothness:
            objective = objective + weight * ca.sum1(ca.vertcat(*_cost(ca, layout, h, x, cost_order)))
        parameters = ca.vertcat(ca.vec(values), *taus_parts, weight, cost_scale)
        self.n_values = value_count * dof
        self.n_parameters = int(parameters.shape[0])
        nlp_x = ca.vertcat(*[ca.vec(v) for v in variables])
        self.n_x = int(nlp_x.shape[0])
        self.g = ca.vertcat(*g)
        self.n_g = int(self.g.shape[0])
        self.callback = _IterationCallback(self.n_x, self.n_g, self.n_parameters)
        options = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
            "ipopt.tol": IPOPT_TOLERANCE,
            "ipopt.acceptable_tol": 1e-7,
            "ipopt.constr_viol_tol": 1e-10,
            "ipopt.max_iter": 3000,
            "ipopt.mu_strategy": "adaptive",
            "iteration_callback": self.callback,
        }
        self._problem, self._options = {"x": nlp_x, "p": parameters, "f": objective, "g": self.g}, options
        self.solver = ca.nlpsol("duration_nlp", "ipopt", self._problem, options)
        self._warm_solver = None
        cost_function = ca.Function("family_cost", [h, x], [ca.sum1(ca.vertcat(*_cost(ca, layout, h, x, cost_order)))])
        self.cost = cost_function
        self.build_time_s = time.perf_counter() - started

    def warm_solver(self):
        """The same NLP with IPOPT's warm-start options (a re-solve after the exchange moved the collocation points),
        built on first use."""
        if self._warm_solver is None:
            import casadi as ca

            options = {**self._options, **WARM_OPTIONS}
            self._warm_solver = ca.nlpsol("duration_nlp_warm", "ipopt", self._problem, options)
        return self._warm_solver

    def solve(self, h0, x0, values, taus, limits_lower, limits_upper, h_bounds, weight, cost_scale, deadline, max_iterations, multipliers=None):
        """One IPOPT solve. h0 (m,), x0 (n_vars, dof): the start; values (value rows, dof); taus (n_taus,); limits_lower,
        limits_upper: (quantities, dof) bounds of the limit rows (normalized); h_bounds: (lower, upper) (m,) each;
        deadline: perf_counter() instant (no iteration predicted to end past it starts); multipliers: {"lam_g", "lam_x"}
        of a previous solve, or None. Returns (h, x, multipliers, stats {status, iterations, timed_out})."""
        c = self.collocation
        lower = np.concatenate([np.zeros(self.n_equalities * self.dof + self.n_stationarity), limits_lower[c.quantity, c.joint]])
        upper = np.concatenate([np.zeros(self.n_equalities * self.dof + self.n_stationarity), limits_upper[c.quantity, c.joint]])
        start = [np.asarray(h0, dtype=float), np.asarray(x0, dtype=float).ravel(order="F")]
        lbx = [h_bounds[0], np.full(x0.size, -np.inf)]
        ubx = [h_bounds[1], np.full(x0.size, np.inf)]
        if self.kkt:
            start.append(np.zeros(self.n_equalities * self.dof))
            lbx.append(np.full(self.n_equalities * self.dof, -np.inf))
            ubx.append(np.full(self.n_equalities * self.dof, np.inf))
        start = np.concatenate(start)
        if multipliers is not None and "x" in multipliers:
            start = multipliers["x"]
        parameters = np.concatenate([np.asarray(values, dtype=float).ravel(order="F"), taus, [weight, cost_scale]])
        arguments = {"x0": start, "p": parameters, "lbx": np.concatenate(lbx), "ubx": np.concatenate(ubx), "lbg": lower, "ubg": upper}
        if multipliers is not None:
            arguments["lam_g0"], arguments["lam_x0"] = multipliers["lam_g"], multipliers["lam_x"]
        self.callback.arm(deadline, max_iterations)
        _one_openmp_thread()
        warm = multipliers is not None and WARM_SOLVER and (self._warm_solver is not None or time.perf_counter() + self.build_time_s < deadline)
        solver = self.warm_solver() if warm else self.solver
        result = solver(**arguments)
        stats = solver.stats()
        solution = np.asarray(result["x"]).ravel()
        h = solution[: self.m]
        x = solution[self.m : self.m + x0.size].reshape(x0.shape, order="F")
        kept = {"x": solution, "lam_g": np.asarray(result["lam_g"]).ravel(), "lam_x": np.asarray(result["lam_x"]).ravel()}
        status = stats.get("return_status", "unknown")
        timed_out = status == STOPPED and self.callback.timed_out
        return h, x, kept, {"status": status, "iterations": int(stats.get("iter_count", 0)), "timed_out": timed_out}


def _row_matrix(layout, segments: np.ndarray, tau: int, order: int) -> sparse.csr_matrix:
    """(k, n_vars) rows of d^order q / dtau^order at tau of each segment, in the stacked coefficients."""
    import casadi as ca

    cols, weights = layout.weights(segments, tau, order)
    k = segments.size
    matrix = sparse.csr_matrix((weights.ravel(), (np.repeat(np.arange(k), cols.shape[1]), cols.ravel())), shape=(k, layout.n_vars))
    matrix.eliminate_zeros()
    coo = matrix.tocoo()
    return ca.DM(ca.Sparsity.triplet(k, layout.n_vars, coo.row.tolist(), coo.col.tolist()), coo.data.tolist())


def _cost(ca, layout, h, x, order: int) -> list:
    """Per joint, sum_i h_i^(1-2c) x_i' G_c x_i: the family's cost int (d^c q / dt^c)^2 dt, normalized units."""
    out = []
    for j in range(x.shape[1]):
        total = 0
        for i in range(layout.m):
            d = int(layout.degrees[i])
            begin = int(layout.offsets[i])
            c = x[begin : begin + d + 1, j]
            total = total + h[i] ** (1 - 2 * order) * ca.dot(c, ca.mtimes(ca.DM(gram(d, order)), c))
        out.append(total)
    return out


class _IterationCallback:
    """IPOPT's iteration callback: stops the solve before a deadline or at an iteration count (set per solve by arm);
    timed_out: the deadline stopped it."""

    def __new__(cls, n_x: int, n_g: int, n_p: int):
        import casadi as ca

        class Callback(ca.Callback):
            def __init__(self):
                ca.Callback.__init__(self)
                self.arm(float("inf"), 10**9)
                self.construct("duration_nlp_iteration", {})

            def arm(self, deadline: float, max_iterations: int) -> None:
                self.deadline, self.max_iterations, self.count = deadline, max_iterations, 0
                self.last, self.step, self.timed_out = None, 0.0, False

            def get_n_in(self):
                return ca.nlpsol_n_out()

            def get_n_out(self):
                return 1

            def get_name_in(self, i):
                return ca.nlpsol_out(i)

            def get_name_out(self, i):
                return "stop"

            def get_sparsity_in(self, i):
                name = ca.nlpsol_out(i)
                if name == "f":
                    return ca.Sparsity.scalar()
                if name in ("x", "lam_x"):
                    return ca.Sparsity.dense(n_x)
                if name in ("g", "lam_g"):
                    return ca.Sparsity.dense(n_g)
                if name == "lam_p":
                    return ca.Sparsity.dense(n_p)
                return ca.Sparsity(0, 0)

            def eval(self, arguments):
                """Stop when the iteration count is reached or the next iteration (as long as the longest one so far;
                the first callback follows IPOPT's set-up, not an iteration) would end past the deadline."""
                self.count += 1
                now = time.perf_counter()
                if self.last is not None:
                    self.step = max(self.step, now - self.last)
                self.last = now
                self.timed_out = now + self.step > self.deadline
                return [1 if (self.count > self.max_iterations or self.timed_out) else 0]

        return Callback()


def _one_openmp_thread() -> None:
    """One OpenMP thread for IPOPT's linear solver (MUMPS in the OpenMP runtime bundled with casadi), once per thread.

    Measured on the 7-joint 20-knot spline (2 cores, shared): 100 ms per solve with the default two threads, 55
    ms with one; the KKT systems here are too small to gain from threads, and the service runs one solve per
    worker process already."""
    if getattr(_THREAD, "openmp", False):
        return
    _THREAD.openmp = True
    import ctypes
    import glob
    import os

    import casadi

    for path in glob.glob(os.path.join(os.path.dirname(casadi.__file__), "libgomp*.so*")):
        try:
            ctypes.CDLL(path).omp_set_num_threads(1)
        except (OSError, AttributeError):
            pass


# ----- the cache -----
BUILDS = [0]
"""Graphs built since import (BUILDS[0]): a cached structure builds none."""
_THREAD = threading.local()


def structure_key(conditions: FamilyConditions, dof: int, quantities: tuple, free_knot_states: bool, smoothness: bool) -> tuple:
    """What decides the NLP's graph: the degrees and segment count, the recorded calls without their values, the
    family's cost order, the joint count, the limited quantities' orders, free_knot_states, smoothness."""
    layout = conditions.record.layout
    return (
        tuple(int(d) for d in layout.degrees),
        layout.m,
        conditions.call_key(),
        conditions.cost_order,
        dof,
        tuple(quantities),
        bool(free_knot_states),
        bool(smoothness),
    )


def cached_nlp(key: tuple) -> DurationNLP | None:
    """The thread's cached NLP for a structure key, or None."""
    cache = getattr(_THREAD, "nlps", None)
    if cache is None:
        return None
    nlp = cache.get(key)
    if nlp is not None:
        cache.move_to_end(key)
    return nlp


def build_nlp(key: tuple, conditions: FamilyConditions, dof: int, quantities: tuple, free_knot_states: bool, smoothness: bool) -> DurationNLP:
    """Build (and cache for this thread) the NLP of a structure."""
    cache = getattr(_THREAD, "nlps", None)
    if cache is None:
        cache = _THREAD.nlps = OrderedDict()
    nlp = DurationNLP(conditions.record.structure(), dof, conditions.cost_order, quantities, free_knot_states, smoothness)
    BUILDS[0] += 1
    cache[key] = nlp
    if len(cache) > NLP_CACHE_SIZE:
        cache.popitem(last=False)
    return nlp


def clear_nlp_cache() -> None:
    """Forget this thread's cached NLPs."""
    cache = getattr(_THREAD, "nlps", None)
    if cache is not None:
        cache.clear()


# ----- the exchange method around the NLP -----
NLP_MAX_SEGMENTS = 200
"""Segments above which the NLP is not built (its graph grows with m * dof; the per-segment fixed point answers)."""
EXCHANGE_ROUNDS = 6
"""NLP solves at most: each one after the first moves the movable collocation points to the exact critical points
of the last answer (re-planned by the family itself)."""
MEMORY = 3
"""Answers whose critical points the movable collocation points keep (each round drops the oldest)."""
EXCHANGE_GAP = 1e-5
"""The exchange stops when a verified answer is within this share of the NLP's last optimum (over its collocation
points, a relaxation of the exact limits up to BOUND_MARGIN): nothing much shorter is left to find near it."""
REPAIR_ROUNDS = 4
"""Re-planned stretches of an answer over a limit: durations times its worst segment factor, re-planned, checked."""
BUILD_SECONDS_PER_ROW = 1e-3
"""Build time of the NLP per constraint row, measured (0.4 to 1.3 ms on 2 shared cores): the graph is not built when
the estimate is past the deadline."""
H_RANGE = 30.0
"""Bounds of each segment duration: the start's divided and multiplied by this (keeps h^-r finite and IPOPT's steps
in the region where the rows are well scaled)."""


@dataclass
class Outcome:
    """What the NLP found. durations: (m,) [s] of the best verified answer, or None when none beat the start;
    trajectory: that answer re-planned by the family; iterations: IPOPT iterations over every solve; solves: the
    solves run; status: IPOPT's status of the last solve; stopped: the wall time or max_iterations stopped it;
    timed_out: the wall time did (a solve, or a step left out because its predicted cost did not fit); reason: why
    nothing was solved (None when something was)."""

    durations: np.ndarray | None = None
    trajectory: object = None
    iterations: int = 0
    solves: int = 0
    status: str = "not_run"
    stopped: bool = False
    timed_out: bool = False
    reason: str | None = None
    build_time_s: float = 0.0


NOT_ENOUGH_TIME = "not enough time left to build the NLP of this structure"


def nlp_quantities(request, limits: dict) -> tuple:
    """The orders the NLP bounds, in its order: 0 with position bounds, then the limited quantities' (1 to 3)."""
    from ..limits import QUANTITY_ORDER

    return ((0,) if position_bounds(request) is not None else ()) + tuple(QUANTITY_ORDER[q] for q in limits)


def start_reason(request, normalization, conditions, weight: float, free_knot_states: bool, deadline: float) -> str | None:
    """Why the NLP cannot start on this request by a deadline (time.perf_counter() instant): it does not apply, or its
    structure is not cached and its estimated build (BUILD_SECONDS_PER_ROW) would end past the deadline; None when it can."""
    reason = applicable(conditions, normalization.limits)
    if reason is not None:
        return reason
    dof = conditions.record.dof
    quantities = nlp_quantities(request, normalization.limits)
    if cached_nlp(structure_key(conditions, dof, quantities, free_knot_states, weight > 0)) is not None:
        return None
    estimate = BUILD_SECONDS_PER_ROW * estimated_rows(conditions.record.layout, dof, quantities)
    if time.perf_counter() + estimate > deadline:
        return f"{NOT_ENOUGH_TIME} (about {estimate:.2g} s; it is cached once built)"
    return None


def applicable(conditions: FamilyConditions | None, quantities: dict) -> str | None:
    """Why the NLP does not apply to these recorded conditions (None when it does)."""
    if conditions is None:
        return "the family does not record linear conditions"
    if conditions.limited:
        return "the family's own limit QP (enforce_limits) is not linear in the knot data"
    m = conditions.record.layout.m
    if m < 2:
        return "one segment: no durations to trade"
    if m > NLP_MAX_SEGMENTS:
        return f"{m} segments is above the NLP's {NLP_MAX_SEGMENTS}"
    if not quantities:
        return "no limited quantity"
    other = sorted(set(quantities) - {"velocity", "acceleration", "jerk"})
    if other:
        return f"the NLP bounds velocity, acceleration and jerk, not {', '.join(other)}"
    return None


def position_bounds(request) -> np.ndarray | None:
    """(2, dof) [min; max] position bounds of a request (limits.position or its robot's; a side may be infinite), or None."""
    bounds = getattr(request, "position_bounds", None)
    return None if bounds is None or callable(bounds) else np.asarray(bounds, dtype=float)


def hermite_coefficients(padded: np.ndarray, h: np.ndarray, knots: np.ndarray, given: dict) -> np.ndarray:
    """(m, dof, 2p+2) coefficients of the odd-degree Hermite spline through the exact knots (m+1, dof) whose knot
    derivatives 1..p are those of an answer's coefficients padded (m, dof, 2p+2) (the mean of both sides at an
    interior knot), or the given ones {(knot, r): (dof,)}; h (m,): the durations. All in normalized units."""
    from ..qp import hermite_matrix
    from ..qp.tables import falling

    m, dof, width = padded.shape
    p = width // 2 - 1
    k = np.arange(width)
    states = [np.asarray(knots, dtype=float)]
    for r in range(1, p + 1):
        start = falling(np.array([r]), r)[0] * padded[:, :, r] / h[:, None] ** r
        end = (padded * falling(k, r)[None, None, :]).sum(axis=2) / h[:, None] ** r
        state = np.empty((m + 1, dof))
        state[0], state[m] = start[0], end[m - 1]
        state[1:m] = (end[:-1] + start[1:]) / 2
        for (knot, order), value in given.items():
            if order == r:
                state[knot] = value
        states.append(state)
    y = np.empty((m, dof, width))
    for r, state in enumerate(states):
        y[:, :, r] = state[:-1] * (h[:, None] ** r)
        y[:, :, p + 1 + r] = state[1:] * (h[:, None] ** r)
    return np.einsum("kl,mdl->mdk", hermite_matrix(p), y)


def estimated_rows(layout, dof: int, quantities: tuple) -> int:
    """The NLP's constraint rows for a layout, joint count and limited orders (equalities and collocation)."""
    rows = layout.n_vars
    for order in quantities:
        rows += sum(fixed_taus(int(d), order).size for d in layout.degrees if order <= d) + layout.m * movable_count(layout.degrees, order)
    return rows * dof


def critical_taus(nlp: DurationNLP, motion, previous: np.ndarray | None = None) -> np.ndarray:
    """(n_taus,) the movable collocation points: per quantity, segment and joint, the exact critical points of a
    normalized motion (the interior roots of the next derivative, an end where there are fewer) first, then the
    previous points but the oldest answer's (a memory of MEMORY answers); without previous, the remaining slots
    take the midpoints between the fixed points."""
    parts, at = [], 0
    for order in nlp.quantities:
        count = critical_count(nlp.layout.degrees, order)
        if not count:
            continue
        m, dof = nlp.m, nlp.dof
        _, tau = motion.segment_extremes(order)  # (m, dof, k): ends first, then the roots (missing ones at an end)
        roots = tau[:, :, 2 : 2 + count]
        if roots.shape[2] < count:
            roots = np.concatenate([roots, np.full(roots.shape[:2] + (count - roots.shape[2],), 0.5)], axis=2)
        size = m * dof * count * MEMORY
        if previous is None:
            fixed = fixed_taus(int(nlp.layout.degrees.max()), order)
            middles = (fixed[1:] + fixed[:-1]) / 2
            older = np.resize(middles, count * (MEMORY - 1))
            older = np.broadcast_to(older, (m, dof, older.size))
        else:
            older = previous[at : at + size].reshape(m, dof, count * MEMORY)[:, :, : count * (MEMORY - 1)]
        parts.append(np.concatenate([roots, older], axis=2).ravel())
        at += size
    return np.concatenate(parts) if parts else np.zeros(0)


def hermite_motion(breaks: np.ndarray, states: np.ndarray):
    """The odd-degree Hermite spline with knot derivatives states (p + 1, m + 1, dof) (positions, velocities, ...) at
    breaks (m + 1,): a PiecewisePolynomial of degree 2p + 1, in the units of its arguments."""
    from ..qp import hermite_matrix
    from ..trajectory import PiecewisePolynomial

    breaks, states = np.asarray(breaks, dtype=float), np.asarray(states, dtype=float)
    p = states.shape[0] - 1
    h = np.diff(breaks)
    m, dof = h.size, states.shape[2]
    y = np.empty((m, dof, 2 * p + 2))
    for r in range(p + 1):
        y[:, :, r] = states[r, :-1] * (h[:, None] ** r)
        y[:, :, p + 1 + r] = states[r, 1:] * (h[:, None] ** r)
    return PiecewisePolynomial(breaks, np.einsum("kl,mdl->mdk", hermite_matrix(p), y))


def hermite_start_applies(conditions: FamilyConditions | None) -> bool:
    """Whether a Hermite spline (hermite_motion) is a start of the free_knot_states NLP of these conditions: every
    segment of degree 2p + 1."""
    if conditions is None:
        return False
    layout = conditions.record.layout
    return bool(layout.uniform and layout.width == 2 * hermite_order(layout) + 2)


def optimize(
    request,
    normalization,
    start,
    deadline: float,
    max_iterations: int,
    weight: float = 0.0,
    free_knot_states: bool = False,
    conditions=None,
    incumbent_s: float | None = None,
    verification_s: float = 0.0,
) -> Outcome:
    """Minimize the total duration of the request's family through its knots from a start (a PiecewisePolynomial on
    the request's clock, through the knots), in the normalized units of ``normalization``.

    Each round solves the cached NLP of the structure and checks the exact peaks of its answer: the family re-planned
    on its durations (planner.solve; with free_knot_states, the NLP's own Hermite spline). Within every limit
    (LIMIT_TOLERANCE) it is a candidate; over, the movable collocation points take the answer's critical points and
    it is solved again, and the answer stretched until it meets the limits is a candidate too (re-planned; with
    free_knot_states, scaled in time, where every given boundary derivative is zero). The shortest verified
    candidate shorter than the start is returned. deadline: time.perf_counter() instant; max_iterations: IPOPT
    iterations per solve; conditions: the request's recorded conditions (record_conditions), recorded here if None;
    incumbent_s: the verified duration [s] an answer must beat, None for the start's (then the start must be verified:
    a start that is not, e.g. another method's timing, comes with the best verified duration so far); verification_s:
    the predicted cost [s] of verifying an answer before one is measured (then the costliest measured): every solve
    ends that long before the deadline so that its answer's verification does too, and no step starts whose
    predicted cost would end past the deadline (``timed_out``)."""
    from ..analysis import position_check
    from ..limits import ratio_within
    from ..trajectory import PiecewisePolynomial
    from .normalization import certification_factor, limit_ratios
    from .optimized_durations import replan
    from .uniform import segment_factors

    limits = normalization.limits
    conditions = record_conditions(request) if conditions is None else conditions
    reason = start_reason(request, normalization, conditions, weight, free_knot_states, deadline)
    if reason is not None:
        return Outcome(reason=reason, timed_out=reason.startswith(NOT_ENOUGH_TIME))
    dof = start.dof
    bounds = position_bounds(request)
    quantities = nlp_quantities(request, limits)
    smoothness = weight > 0
    key = structure_key(conditions, dof, quantities, free_knot_states, smoothness)
    outcome = Outcome()
    nlp = cached_nlp(key)
    if nlp is None:
        nlp = build_nlp(key, conditions, dof, quantities, free_knot_states, smoothness)
        outcome.build_time_s = nlp.build_time_s
    structure = conditions.record.structure()
    values = structure.write_values(conditions.record._values, np.empty((structure.value_rows.size, dof)))
    order = structure.value_order
    values = values - np.where(order[:, None] == 0, normalization.offset[None, :], 0.0)
    values = np.ldexp(values, order[:, None] * normalization.time_exponent - normalization.position_exponents[None, :])
    scalable = not np.any(values[order > 0])  # every given boundary derivative is zero: time scaling keeps them
    motion = normalization.motion(start)
    h0 = np.diff(motion.breaks)
    x = nlp.layout.stacked(motion.coefficients)
    upper = np.array([limits[q] for q in limits]) * (1 - BOUND_MARGIN)  # (quantities, dof)
    lower = -upper
    if bounds is not None:  # min <= q <= max, normalized: (bound - q0) / 2^e_j, a margin inside
        normalized = np.ldexp(bounds - normalization.offset[None, :], -normalization.position_exponents[None, :])
        upper = np.vstack([normalized[1:] - BOUND_MARGIN, upper])
        lower = np.vstack([normalized[:1] + BOUND_MARGIN, lower])
    h_bounds = (h0 / H_RANGE, h0 * H_RANGE)
    cost_start = float(nlp.cost(h0, x)) if smoothness else 1.0
    relative_weight = weight / cost_start if smoothness and cost_start > 0 else 0.0
    taus = critical_taus(nlp, motion)
    best_total = float(h0.sum()) if incumbent_s is None else float(np.ldexp(incumbent_s, -normalization.time_exponent))
    h, warm = h0, None
    t0 = start.start_time
    degrees = None if nlp.layout.uniform else nlp.layout.degrees
    exact_knots, given_ends = None, {}
    knots = conditions.record.knot_positions
    p = hermite_order(nlp.layout)
    if free_knot_states and knots is not None and nlp.layout.uniform and nlp.layout.width == 2 * p + 2:
        # the Hermite form on the exact knot positions and the given boundary derivatives (the NLP meets them to its tolerance)
        exact_knots = np.ldexp(np.asarray(knots, dtype=float) - normalization.offset, -normalization.position_exponents)
        at = 0
        for block in structure.value_blocks:
            rows = block.left.size
            if not block.knots and 1 <= block.order <= p and rows == 1:
                knot = int(block.left[0]) + block.tau_left
                given_ends[(knot, block.order)] = values[at]  # (dof,) d^r q / dt^r in normalized units
            at += rows

    verification = [verification_s]  # the costliest verification so far [s] (the caller's prediction before one)

    def fits(seconds: float) -> bool:
        """Whether a step of this predicted cost ends by the deadline (when not, the wall time stopped the NLP)."""
        if time.perf_counter() + seconds <= deadline:
            return True
        outcome.timed_out = True
        return False

    def verified(durations, coefficients):
        """(trajectory, normalized motion, within) of an answer: normalized durations (m,) and stacked coefficients."""
        began = time.perf_counter()
        try:
            return _verified(durations, coefficients)
        finally:
            verification[0] = max(verification[0], time.perf_counter() - began)

    def _verified(durations, coefficients):
        if free_knot_states:
            padded = nlp.layout.padded(coefficients)
            if exact_knots is not None:
                padded = hermite_coefficients(padded, durations, exact_knots, given_ends)
            normalized = PiecewisePolynomial(np.concatenate([[0.0], np.cumsum(durations)]), padded.copy(), degrees)
            trajectory = normalization.restore(normalized)
        else:
            trajectory = replan(request, t0, np.ldexp(durations, normalization.time_exponent))
            normalized = normalization.motion(trajectory)
        within = ratio_within(normalization.limit_ratio(normalized)) and not position_check(trajectory, bounds)
        return trajectory, normalized, within

    def consider(durations, trajectory):
        nonlocal best_total
        total = float(durations.sum())
        if total < best_total * (1 - 1e-12):
            best_total = total
            outcome.durations, outcome.trajectory = np.ldexp(durations, normalization.time_exponent), trajectory

    def repair(durations, coefficients, normalized):
        """The answer stretched until it meets the limits, a candidate when verified."""
        for _ in range(REPAIR_ROUNDS):
            if free_knot_states:
                if not scalable:
                    return
                worst = certification_factor(limit_ratios(normalized, limits)) * (1 + 1e-12)
            else:
                worst = max(float(segment_factors(normalized, limits).max()), 1.0) * (1 + 1e-12)
            if not np.isfinite(worst) or durations.sum() * worst >= best_total or not fits(verification[0]):
                return
            durations = durations * worst
            trajectory, normalized, within = verified(durations, coefficients)
            if within:
                consider(durations, trajectory)
                return

    for _ in range(EXCHANGE_ROUNDS):
        if not fits(verification[0]):
            outcome.stopped = True
            break
        h_new, x_new, warm, stats = nlp.solve(
            h, x, values, taus, lower, upper, h_bounds, relative_weight, 1.0, deadline - verification[0], max_iterations, multipliers=warm
        )
        outcome.solves += 1
        outcome.iterations += stats["iterations"]
        outcome.status = stats["status"]
        outcome.stopped = outcome.status == STOPPED
        outcome.timed_out = outcome.timed_out or stats["timed_out"]
        if not (np.all(np.isfinite(h_new)) and np.all(h_new > 0) and np.all(np.isfinite(x_new))):
            break
        trajectory, normalized, within = verified(h_new, x_new)
        if within:
            consider(h_new, trajectory)
            break
        taus = critical_taus(nlp, normalized, taus)
        h, x = h_new, x_new
        repair(h_new, x_new, normalized)
        if outcome.stopped or best_total <= h_new.sum() * (1 + EXCHANGE_GAP):
            break
    return outcome
