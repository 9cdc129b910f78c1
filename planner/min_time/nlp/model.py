"""The segment-duration NLP of ``optimized_durations``: one CasADi graph per structure of the family's recorded rows.

In the normalized units of planner.min_time.normalization (positions (q - q0) / 2^e_j, time / 2^e):

- variables: the segment durations h (m,) (bounded), the stacked normalized coefficients X (n_vars, dof)
  (x[offset_i + k, j] = c_{i,k,j}, q_ij(tau) = sum_k c_{i,k,j} tau^k) and, where the family leaves boundary
  values free for its cost to choose, the multipliers of that choice;
- equalities: the family's rows (planner.min_time.nlp.record) with h symbolic: a value row sum w x = value h^r, a
  continuity row (sum w_l x_l) (h_r / h_l)^(r/2) = (sum w_r x_r) (h_l / h_r)^(r/2) (both sides divided by
  (h_l h_r)^(r/2): O(1) whatever the spacing); where the family has free values (via_points' null boundary values),
  the stationarity of its cost sum_i h_i^(1-2c) x_i' G_c x_i (the planner's own choice of them), scaled per
  segment by h_i^(2c-1);
- with ``free_knot_states`` the continuity rows above order p (p = 1 for degree 3 and 4, 2 for degree 5) are
  left out and the free values are not tied to the cost: the interior knot derivatives 1..p (and any free
  boundary value) become variables, a C1 cubic or C2 quintic Hermite spline;
- inequalities: |q^(r)| <= limit_r (1 - BOUND_MARGIN), and min <= q <= max with position bounds (limits.position or
  the robot's), at collocation points of every segment, joint and limited quantity: both ends, d - r evenly spaced
  interior points, and movable points (parameters) that the exchange method (planner.min_time.nlp.exchange) puts at
  the exact critical points of the last MEMORY answers;
- objective: sum h, plus ``weight`` times the family's cost relative to the start's (smoothness).

No CasADi expression is built per request: a structure (the recorded calls' kinds, segments, ends and
orders, the degrees, the joint count, the limited quantities, free_knot_states, smoothness) maps to one
``DurationNLP`` (SX graph, IPOPT instance, iteration callback), cached per thread (an IPOPT instance and its
callback hold per-solve state). Values, limits, the movable taus and the bounds are its call arguments.
``BUILDS`` counts the graphs built; BUILD_SECONDS_PER_ROW predicts a build's cost.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ...qp import gram
from ...qp.blocks import MATCH, PARAMETER, VALUE
from ...qp.tables import falling
from .record import FamilyConditions, hermite_order

if TYPE_CHECKING:
    import scipy.sparse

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

MEMORY = 3
"""Answers whose critical points the movable collocation points keep (each round drops the oldest)."""
BUILD_SECONDS_PER_ROW = 1e-3
"""Build time of the NLP per constraint row, measured (0.4 to 1.3 ms on 2 shared cores): the graph is not built when
the estimate is past the deadline."""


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


def _row_matrix(layout, segments: np.ndarray, tau: int, order: int) -> scipy.sparse.csr_matrix:
    """(k, n_vars) rows of d^order q / dtau^order at tau of each segment, in the stacked coefficients."""
    import casadi as ca
    import scipy.sparse as sparse  # here, not at `import planner` (~0.1 s)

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

    The KKT systems here are too small to gain from threads (docs/design-decisions.md, "Optimized durations"), and
    the service runs one solve per worker process already."""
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
    layout = conditions.space.layout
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
    nlp = DurationNLP(conditions.space.structure(), dof, conditions.cost_order, quantities, free_knot_states, smoothness)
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


def estimated_rows(layout, dof: int, quantities: tuple) -> int:
    """The NLP's constraint rows for a layout, joint count and limited orders (equalities and collocation)."""
    rows = layout.n_vars
    for order in quantities:
        rows += sum(fixed_taus(int(d), order).size for d in layout.degrees if order <= d) + layout.m * movable_count(layout.degrees, order)
    return rows * dof
