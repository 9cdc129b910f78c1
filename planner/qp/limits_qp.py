"""The limit QP: the cost over the conditions with |d^r q / dt^r| <= limit_r (r = 1, 2, 3) everywhere.

With the free values z of the null-space form x = X0 + N z (X0 (n_vars, dof), N (n_vars, f)), each joint
solves a small dense QP over z (planner.qp.backends) whose inequalities bound the limited quantities at
COLLOCATION_POINTS per segment, by an exchange method: the answer is checked exactly (root-based peaks);
where a limit is exceeded by more than LIMIT_TOLERANCE, a collocation point is added at the peak and follows
it from round to round, the peak's curvature entering the cost with the point's multiplier (a sequential
QP), until the exact check passes (EXCHANGE_ROUNDS at most). Every QP is a relaxation of the exact problem,
so only a QP the solver proves infeasible is "infeasible". Limits are in units/s^r, per joint.

Position bounds (limits.position, [min, max] per joint) enter the same way, as min <= q <= max at the
collocation points inside each segment (its ends are knots, fixed by the conditions, and checked first: a
knot outside its bounds is infeasible at once) and at the exact extremes the exchange finds, from the roots
of the velocity; they meet the bounds within planner.limits.position_slack.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..caps import CAPS
from ..errors import InfeasibleProblem, PlannerError, SolverFailure, SolverTimeout
from ..limits import LIMIT_TOLERANCE, POSITION, QUANTITIES, QUANTITY_ORDER, position_slack
from ..limits import ratio as peak_ratio
from ..trajectory import PiecewisePolynomial
from .backends import BACKEND_NAMES, QPFailure, solve_small_qp
from .tables import falling

COLLOCATION_POINTS = 16  # per segment, ends included (position: inside, the ends are knots), for limit inequalities
HUMP_SEPARATION = 0.25  # normalized time: position peaks of a segment further apart are followed by points of their own
QP_INFINITY = 1e20
"""The QP bound standing for an absent bound (a robot's continuous joint, or a joint the robot gives no velocity
limit while others have one): qpOASES' own infinity."""
ORDER = {POSITION: 0, **QUANTITY_ORDER}
"""Derivative order of each bounded quantity, the position's included."""
EXCHANGE_ROUNDS = 30  # QPs per joint at most, each with the instants of the previous one's excesses added


def require_finite(trajectory: PiecewisePolynomial) -> None:
    """Raise SolverFailure when a motion's derivatives overflow floating point (before any root finding on them)."""
    if not np.isfinite(trajectory.derivative_stack()).all():
        raise SolverFailure(
            "enforce_limits: the motion's derivatives overflow floating point (non-finite numbers); rescale the units of times or positions"
        )


def raise_if_violated(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray], prefix: str, position: np.ndarray | None = None) -> None:
    """Raise InfeasibleProblem when a motion without freedom exceeds a limit or leaves its position bounds (2, dof)."""
    if position is not None:
        values, taus = trajectory.segment_extremes(0)  # (m, dof, k)
        for j in range(trajectory.dof):
            exceeded = position_excess(values[:, j], taus[:, j], float(position[0, j]), float(position[1, j]))
            if not exceeded:
                continue
            _, segment, tau, _, sign, value = max(exceeded, key=lambda e: e[3])
            bound = position[1 if sign > 0 else 0, j]
            at = float(trajectory.breaks[segment] + tau * trajectory.intervals[segment])
            raise InfeasibleProblem(
                f"enforce_limits: {prefix} joint {j} reaches position {value:.9g} {'above its max' if sign > 0 else 'below its min'} "
                f"{bound:.9g} at t={at:.6g}; move the knots, lengthen or shorten the times, or leave boundary values free (null)",
                loc=("limits", POSITION),
            )
    if not limits:
        return
    values, instants = trajectory.peaks([QUANTITY_ORDER[q] for q in limits])
    for (q, limit), value, at in zip(limits.items(), values, instants):
        ratio = peak_ratio(value, limit)
        j = int(np.argmax(ratio))
        if ratio[j] > 1 + LIMIT_TOLERANCE:
            raise InfeasibleProblem(
                f"enforce_limits: {prefix} joint {j} reaches |{q}| {abs(value[j]):.6g} > {limit[j]:.6g} at t={at[j]:.6g}; "
                "lengthen the times, leave boundary values free (null), or use time_scaling"
            )


class Grid:
    """The fixed collocation points of a limit QP: rows on the free values (c, f), offsets (c, dof) (the
    rows on X0), and each row's quantity index; COLLOCATION_POINTS per segment, quantity-major."""

    def __init__(self, rows: np.ndarray, offsets: np.ndarray, quantities: int, segments: int):
        self.rows, self.offsets, self.segments = rows, offsets, segments
        self.size = rows.shape[0]
        self.quantity = np.repeat(np.arange(quantities), segments * COLLOCATION_POINTS)

    def segment_rows(self, quantity: int, segment: int) -> slice:
        """The rows of one quantity in one segment."""
        start = (quantity * self.segments + segment) * COLLOCATION_POINTS
        return slice(start, start + COLLOCATION_POINTS)


class Peak:
    """A peak the exchange follows: quantity index, segment, sign of the value; its collocation point's instant
    tau, row (f,) and offset; its curvature (f, f) as a function of the free values, and the multiplier of
    its point in the last QP."""

    def __init__(self, quantity: int, segment: int, sign: float, multiplier: float):
        self.quantity, self.segment, self.sign, self.multiplier = quantity, segment, sign, multiplier
        self.tau, self.row, self.offset, self.curvature = 0.0, None, 0.0, None


def position_excess(values: np.ndarray, tau: np.ndarray, lower: float, upper: float) -> list[tuple]:
    """[(0, segment, tau, severity, sign, value)] for every candidate of one joint's position that leaves
    [lower, upper] by more than position_slack, worst first in each segment: its tau, how far out relative
    to the bounds' magnitude, sign +1 above upper / -1 below lower, and its value. Every such candidate,
    not only the segment's worst: a segment between two knots at a bound can rise above it in two humps.
    values, tau: (m, k) the segments' position candidates (PiecewisePolynomial.segment_extremes(0) of the joint);
    a bound may be infinite (none on that side). The slack is at the motion's own scale (max |values|), as
    the analysis' check (planner.analysis.position_violations) takes it."""
    below, above = lower - values, values - upper
    beyond = np.maximum(below, above)
    slack = float(position_slack(lower, upper, float(np.abs(values).max(initial=0.0))))
    scale = max(slack / LIMIT_TOLERANCE, np.finfo(float).tiny)
    out = []
    for segment, slot in zip(*np.nonzero(beyond > slack)):
        sign = 1.0 if above[segment, slot] >= below[segment, slot] else -1.0
        out.append((0, int(segment), float(tau[segment, slot]), float(beyond[segment, slot] / scale), sign, float(values[segment, slot])))
    out.sort(key=lambda e: (e[1], -e[3]))
    return out


def excess(trajectory: PiecewisePolynomial, limits: dict[str, float], position: tuple[float, float] | None = None) -> list[tuple]:
    """[(quantity index, segment, tau, severity, sign, value)] of one joint's motion, for every segment and
    limited quantity whose exact extreme exceeds its limit: by more than LIMIT_TOLERANCE relative (severity
    |extreme| / limit), or for the position (index 0 when position = (min, max) is given, the others after
    it) outside [min, max] by more than position_slack (severity: how far out, relative to the bounds'
    magnitude). The segment's worst candidate. Raises SolverFailure for a motion that is not finite."""
    require_finite(trajectory)
    out = []
    if position is not None:
        values, tau = trajectory.segment_extremes(0)  # (m, 1, k)
        out = position_excess(values[:, 0], tau[:, 0], position[0], position[1])
    first = 0 if position is None else 1
    for i, (q, limit) in enumerate(limits.items(), start=first):
        values, tau = trajectory.segment_extremes(QUANTITY_ORDER[q])  # (m, 1, k)
        values, tau = values[:, 0], tau[:, 0]
        ratio = peak_ratio(values, limit)
        best = ratio.argmax(axis=1)
        segments = np.arange(best.size)
        worst = ratio[segments, best]
        for segment in np.flatnonzero(worst > 1 + LIMIT_TOLERANCE):
            value = values[segment, best[segment]]
            out.append((i, int(segment), float(tau[segment, best[segment]]), float(worst[segment]), 1.0 if value > 0 else -1.0, float(value)))
    return out


def solve_with_limits(
    space, cost_order: int, limits: dict[str, np.ndarray], backend: str, path: str = "auto", position: np.ndarray | None = None
) -> tuple[PiecewisePolynomial, dict]:
    """Inequality QP on a CoefficientSpace: the cost over its conditions, with |q^(r)| <= limit_r and
    min <= q <= max everywhere, by an exchange method.

    Each joint's QP first bounds the limited quantities at COLLOCATION_POINTS per segment. Its answer is
    checked exactly (every segment's extremes, from the roots of the next derivative); where a limit is
    exceeded by more than LIMIT_TOLERANCE, a collocation point is added at that segment's worst
    instant, and the QP is solved again; a point added earlier follows its peak from round to round.
    With the multiplier of each such point, the QP's cost gains the curvature of that peak as a function
    of the free values (the Lagrangian Hessian of the exact problem: a sequential QP), so the points
    reach the peaks' tangency instants in a few rounds instead of crowding around them. The bounds stay
    at the limits, so every QP is a relaxation of the exact problem: when the solver proves one
    infeasible, no motion meets the limits. Where the solver's own accuracy leaves a bounded point
    beyond its bound, that quantity's bounds are tightened by limit / value (position bounds: moved
    inwards by the overshoot).

    limits: {quantity: (dof,)} in units/s^r; position: (2, dof) [min; max] position bounds, or None;
    backend: 'qpoases' or 'osqp'; path: the square solve of the basis (CoefficientSpace.solve). Raises
    InfeasibleProblem (also for a knot outside its position bounds, named), SolverFailure (the solver failed
    numerically, or EXCHANGE_ROUNDS did not converge), SolverTimeout.
    """
    started = time.perf_counter()
    if position is not None:
        check_knots(space.knot_positions, space.breaks, position)
    x0, null, basis_backend = space.basis(path)
    free = null.shape[1]
    if free == 0:
        trajectory = space.trajectory(x0)
        space.check_conditions(trajectory)
        require_finite(trajectory)
        raise_if_violated(trajectory, limits, "the knots and boundary values leave no freedom, and", position)
        return trajectory, {"backend": basis_backend, "solve_time_s": time.perf_counter() - started}
    hn = space.cost_times(null, cost_order)
    reduced = null.T @ hn
    reduced = 0.5 * (reduced + reduced.T)
    linear = hn.T @ x0  # (f, dof)
    rows, orders = collocation(space, limits, position is not None)
    grid = Grid(rows @ null, rows @ x0, len(orders), space.h.size)
    z = np.empty((free, space.dof))
    deadline = started + CAPS.qp_max_wall_time_s
    used = set()
    for j in range(space.dof):
        bounds = None if position is None else (float(position[0, j]), float(position[1, j]))
        touching = None if position is None else tangency(space, j, null, x0[:, j], position[:, j])
        z[:, j] = exchange(
            space,
            j,
            2 * reduced,
            2 * linear[:, j],
            grid,
            null,
            x0[:, j],
            {q: float(limits[q][j]) for q in orders if q != POSITION},
            backend,
            deadline,
            used,
            bounds,
            touching,
        )
    trajectory = space.trajectory(x0 + null @ z)
    space.check_conditions(trajectory)
    names = [BACKEND_NAMES[b] for b in (backend, "osqp" if backend == "qpoases" else "qpoases") if b in used]  # the chosen one first
    return trajectory, {"backend": "+".join([basis_backend, *names]), "solve_time_s": time.perf_counter() - started}


def check_knots(knots: np.ndarray | None, breaks: np.ndarray, position: np.ndarray) -> None:
    """Raise InfeasibleProblem naming the first knot (N, dof) outside its position bounds (2, dof) [min; max]
    by more than position_slack (at the knots' scale): no motion through it meets them. None: a space without
    knots, nothing to check."""
    if knots is None:
        return
    slack = position_slack(position[0], position[1], np.abs(knots).max(axis=0))
    outside = (knots < position[0] - slack) | (knots > position[1] + slack)
    if outside.any():
        i, j = (int(x) for x in np.argwhere(outside)[0])
        value, lower, upper = float(knots[i, j]), float(position[0, j]), float(position[1, j])
        raise InfeasibleProblem(
            f"enforce_limits: knot {i} (t={float(breaks[i]):.6g}) of joint {j} is at position {value!r}, outside limits.position "
            f"[{lower!r}, {upper!r}]: no motion through it stays within the bounds; move the knot inside them or widen the bounds",
            loc=("limits", POSITION),
        )


def tangency(space, joint: int, null: np.ndarray, x0: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Rows (t, f) on the free values and their bounds (t,), (t,) that keep a joint's motion from leaving its
    position bounds [min, max] at a knot on one of them (within position_slack): the velocity just after it
    points inwards or is 0, and just before it outwards or 0 (with a continuous velocity: 0). Every motion
    within the bounds meets them; without them the exchange would chase a peak that closes in on the knot.
    The far side of each row is Markov's bound for a polynomial of degree n on an interval h within the
    bounds, |q'| <= n^2 (max - min) / h (also met by every such motion), so every QP stays a relaxation.
    None when no knot of the joint is on a bound."""
    knots = space.knot_positions
    if knots is None:
        return None
    lower, upper = float(bounds[0]), float(bounds[1])
    values = knots[:, joint]
    scale = float(np.abs(values).max(initial=0.0))
    slack = float(position_slack(lower, upper, scale))
    rows, low, high = [], [], []
    m = space.h.size
    for i in np.flatnonzero((values <= lower + slack) | (values >= upper - slack)):
        inward = 1.0 if values[i] <= lower + slack else -1.0  # the direction back inside
        sides = [(i, 0.0, inward)] if i < m else []  # (segment, tau, sign of the velocity that is allowed) after the knot
        if i > 0:
            sides.append((i - 1, 1.0, -inward))  # before it: arriving from inside
        built = []
        for segment, tau, sign in sides:
            columns, weights = limit_row(space, 1, segment, tau)
            row, offset = weights @ null[columns], float(weights @ x0[columns])
            markov = float(space.layout.degrees[segment]) ** 2 * (upper - lower) / float(space.h[segment])
            if not math.isfinite(markov):  # a bound on one side only: no far side, the tolerance at the knots' scale
                markov = float(space.layout.degrees[segment]) ** 2 * max(scale, abs(values[i])) / float(space.h[segment])
                ends = (0.0, QP_INFINITY) if sign > 0 else (-QP_INFINITY, 0.0)
            else:
                ends = (0.0, markov) if sign > 0 else (-markov, 0.0)
            if not np.abs(row).max(initial=0.0) > 1e-12 * np.abs(weights).max() * max(1.0, np.abs(null[columns]).max(initial=0.0)):
                outward_velocity(space, joint, i, segment, sign * offset, upper - lower, slack, values[i])  # fixed by the conditions
                continue  # (a given boundary velocity): nothing to choose
            built.append((row, offset, ends, markov))
        if len(built) == 2 and np.allclose(built[0][0], built[1][0], rtol=1e-12, atol=0.0) and np.isclose(built[0][1], built[1][1], rtol=1e-12):
            row, offset, _, markov = built[0]
            built = [(row, offset, (0.0, 0.0), markov)]  # continuous velocity: both sides say 0
        for row, offset, (a, b), markov in built:
            rows.append(row)
            low.append(max(a - LIMIT_TOLERANCE * markov - offset, -QP_INFINITY))
            high.append(min(b + LIMIT_TOLERANCE * markov - offset, QP_INFINITY))
    if not rows:
        return None
    return np.array(rows), np.array(low), np.array(high)


def outward_velocity(space, joint: int, knot: int, segment: int, inward_velocity: float, span: float, slack: float, value: float) -> None:
    """Raise InfeasibleProblem when a knot on a position bound has a fixed velocity (a given boundary value)
    pointing out of the bounds by so much that every motion leaves them by more than the slack. By Markov's
    inequality a polynomial of degree n within bounds of span s has |q''| <= n^4 s / h^2, so an outward
    velocity v carries it beyond the bound by at least min(v^2 h^2 / (2 n^4 s), v h / 2) within the segment:
    more than twice the slack when v > max(2 n^2 sqrt(slack s) / h, 4 slack / h). Without a far bound (s
    infinite) nothing is proven here (the QP decides). inward_velocity: the velocity along the inward direction."""
    if not math.isfinite(span) or inward_velocity >= 0.0:
        return
    n, h = float(space.layout.degrees[segment]), float(space.h[segment])
    if -inward_velocity > max(2.0 * n**2 * math.sqrt(slack * span) / h, 4.0 * slack / h):
        side = "end" if knot > segment else "start"
        raise InfeasibleProblem(
            f"enforce_limits: knot {knot} (t={float(space.breaks[knot]):.6g}) of joint {joint} is on a position bound ({float(value)!r}) and the "
            f"given {side} velocity there points out of limits.position (by {-inward_velocity:.6g}): every motion leaves the bounds "
            "just after it; give a velocity pointing inside (or 0), or leave it free (null)",
            loc=("limits", POSITION),
        )


def exchange(
    space,
    joint: int,
    hessian,
    gradient,
    grid: Grid,
    null,
    x0,
    limits: dict[str, float],
    backend: str,
    deadline: float,
    used: set,
    position: tuple[float, float] | None = None,
    touching: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The free values (f,) of one joint whose motion meets its limits (see solve_with_limits).

    hessian (f, f), gradient (f,): the joint's QP cost; null (n_vars, f), x0 (n_vars,): its motion is
    x0 + null z; limits: {quantity: limit}; position: (min, max) or None (its quantity is index 0 of the
    grid); touching: the velocity rows of its knots on a position bound (tangency), or None; deadline:
    perf_counter() time after which it gives up; used: collects the backends that solved its QPs."""
    layout = space.layout
    orders = ([POSITION] if position is not None else []) + list(limits)
    peaks: list[Peak] = []
    tighten = np.ones(len(orders))
    z = np.zeros(null.shape[1])
    limit = np.array([np.nan if q == POSITION else limits[q] for q in orders])
    symmetric = np.array([q != POSITION for q in orders])
    if position is not None:
        lower, upper = position
        inset = 0.0  # the position bounds moved inwards by the solver's own overshoot
        knots = space.knot_positions
        slack = float(position_slack(lower, upper, 0.0 if knots is None else float(np.abs(knots[:, joint]).max(initial=0.0))))
    for rounds in range(1, EXCHANGE_ROUNDS + 1):
        a = np.vstack([grid.rows] + [p.row for p in peaks]) if peaks else grid.rows
        offset = np.concatenate([grid.offsets[:, joint], [p.offset for p in peaks]])
        quantity = np.concatenate([grid.quantity, np.array([p.quantity for p in peaks], dtype=int)])
        bound = (limit * tighten)[quantity]
        low, high = np.maximum(-bound - offset, -QP_INFINITY), np.minimum(bound - offset, QP_INFINITY)  # inf: a robot joint without that limit
        if position is not None:
            rows = quantity == 0
            low[rows] = np.maximum((lower + inset) - offset[rows], -QP_INFINITY)  # an infinite side: a row that never binds
            high[rows] = np.minimum((upper - inset) - offset[rows], QP_INFINITY)
        curvature = sum((p.multiplier * p.curvature for p in peaks), np.zeros_like(hessian))
        rows, lows, highs = (
            (a, low, high)
            if touching is None
            else (np.vstack([a, touching[0]]), np.concatenate([low, touching[1]]), np.concatenate([high, touching[2]]))
        )
        try:
            z, multipliers, solved_by = solve_small_qp(backend, hessian + curvature, gradient - curvature @ z, rows, lows, highs)
            used.add(solved_by)
        except QPFailure as failure:
            tightened = bool((tighten < 1).any()) or (position is not None and inset > 0)
            raise limit_failure(failure, joint, rounds, grid.size, len(peaks), tightened) from None
        for p, multiplier in zip(peaks, multipliers[grid.size :]):
            p.multiplier = multiplier
        x = x0 + null @ z
        exceeded = excess(PiecewisePolynomial(space.breaks, layout.padded(x[:, None]), None if layout.uniform else layout.degrees), limits, position)
        if not exceeded:
            return z
        if time.perf_counter() > deadline:
            raise SolverTimeout(
                f"enforce_limits: the exchange ran out of its {CAPS.qp_max_wall_time_s} s budget for joint {joint} after "
                f"{rounds} rounds ({grid.size} collocation points and {len(peaks)} following the peaks)",
                loc=("enforce_limits",),
            )
        values = a @ z + offset  # the solver's own accuracy at the points it bounds
        with np.errstate(invalid="ignore"):
            bounded = np.abs(values) / limit[quantity]
        for i in range(len(orders)):
            if not symmetric[i]:
                overshoot = max(float((lower - values[quantity == i]).max(initial=0.0)), float((values[quantity == i] - upper).max(initial=0.0)))
                if overshoot > 0.5 * slack:
                    inset += overshoot
                continue
            worst = bounded[quantity == i].max(initial=0.0)
            if worst > 1 + 0.5 * LIMIT_TOLERANCE:
                tighten[i] /= worst
        moved = set()
        for i, segment, tau, _severity, sign, _value in exceeded:
            if tau <= 0.0 or tau >= 1.0:  # at a segment end: a bounded point (or a knot), its excess is the solver's accuracy
                continue
            if position is not None and i == 0:  # a position segment can have two humps: the point nearest in tau follows
                near = [p for p in peaks if (p.quantity, p.segment, p.sign) == (i, segment, sign) and abs(p.tau - tau) < HUMP_SEPARATION]
                peak = min(near, key=lambda p: abs(p.tau - tau), default=None)
                if peak is not None and peak in moved:
                    continue  # a second candidate of the same hump (a repeated root)
            else:
                peak = next((p for p in peaks if (p.quantity, p.segment, p.sign) == (i, segment, sign)), None)
            if peak is None:
                peak = Peak(i, segment, sign, multiplier=float(multipliers[grid.segment_rows(i, segment)].sum()))
                peaks.append(peak)
            place(space, peak, tau, ORDER[orders[i]], null, x0, x)
            moved.add(peak)
    i, segment, tau, severity, sign, value = max(exceeded, key=lambda e: e[3] - (0.0 if orders[e[0]] == POSITION else 1.0))
    at = float(space.breaks[segment] + tau * space.h[segment])
    rounds_done = (
        f"after {EXCHANGE_ROUNDS} exchange rounds ({grid.size} collocation points and {len(peaks)} moved to the peaks the exact check found)"
    )
    if orders[i] == POSITION:
        side = f"above its max {upper!r}" if sign > 0 else f"below its min {lower!r}"
        what = f"joint {joint} still reaches position {value:.12g} {side}"
    else:
        what = f"joint {joint} still exceeds |{orders[i]}| by a factor {severity:.12g}"
    raise SolverFailure(
        f"enforce_limits: {rounds_done} {what} at t={at:.6g}; the limits are at the edge of feasibility: relax them slightly or lengthen the times",
        loc=("limits", orders[i]),
    )


def place(space, peak: Peak, tau: float, order: int, null: np.ndarray, x0: np.ndarray, x: np.ndarray) -> None:
    """Move a peak's collocation point to tau: its row on the free values and its offset (d^order q/dt^order
    = row z + offset), and the peak's curvature c c^T / |q^(order+2)| as a function of z, with c the row
    of q^(order+1) at tau (zero where tau is no strict maximum). x0: (n_vars,) X0 of the joint; x: its
    current stacked coefficients."""
    peak.tau = tau
    columns, weights = limit_row(space, order, peak.segment, tau)
    peak.row, peak.offset = weights @ null[columns], float(weights @ x0[columns])
    columns, slope = limit_row(space, order + 1, peak.segment, tau)
    c = slope @ null[columns]
    columns, bend = limit_row(space, order + 2, peak.segment, tau)
    kappa = float(bend @ x[columns]) * peak.sign  # negative at a strict maximum of sign * q^(order)
    peak.curvature = np.outer(c, c) / -kappa if kappa < 0 else np.zeros((c.size, c.size))


def limit_row(space, order: int, segment: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Columns (w,) and weights (w,) of d^order q/dt^order at (segment, tau) in the stacked unknowns (time units)."""
    layout = space.layout
    degree = int(layout.degrees[segment])
    k = np.arange(degree + 1)
    weights = falling(k, order) * tau ** np.maximum(k - order, 0) / space.h[segment] ** order
    return layout.offsets[segment] + k, weights


def limit_failure(failure: QPFailure, joint: int, rounds: int, grid: int, peaks: int, tightened: bool) -> PlannerError:
    """The typed error for a QP the solver did not solve, in plain words, with the solver's own status
    as the error entry's ``solver_status``."""
    tried = f"{grid} collocation points" + (f" and {peaks} following the peaks the exact check found, in exchange round {rounds}" if peaks else "")
    details = {"solver_status": failure.status}
    if failure.kind == "overflow":
        return SolverFailure(
            f"enforce_limits: the limit QP of joint {joint} overflows floating point (non-finite numbers); rescale the units of times or positions",
            loc=("limits",),
            details=details,
        )
    if failure.kind == "timeout":
        return SolverTimeout(
            f"enforce_limits: the QP solver ran out of its {CAPS.qp_max_wall_time_s} s budget for joint {joint} ({tried})",
            loc=("enforce_limits",),
            details=details,
        )
    if failure.kind == "infeasible" and not tightened:
        return InfeasibleProblem(
            f"enforce_limits: no motion through the given knots and times meets the limits: for joint {joint} they cannot "
            f"be met even at {tried} alone, which asks less than the limits at every instant; lengthen the times, relax "
            "the limits, or leave boundary values free (null)",
            loc=("limits",),
            details=details,
        )
    if failure.kind == "infeasible":
        return SolverFailure(
            f"enforce_limits: for joint {joint} the QP solver meets the limits only to within its accuracy, and with them "
            f"tightened by that much no motion is left ({tried}); relax the limits slightly",
            loc=("limits",),
            details=details,
        )
    return SolverFailure(
        f"enforce_limits: the QP solvers (qpOASES, then OSQP) failed numerically for joint {joint} ({tried}); relax the limits or lengthen the times",
        loc=("enforce_limits",),
        details=details,
    )


def collocation(space, limits: dict[str, np.ndarray], position: bool = False):
    """Sparse rows (P m per quantity, n_vars) evaluating each bounded quantity, the position first (when
    position) and then the limited ones in the order of QUANTITIES, at P = COLLOCATION_POINTS per segment
    (time units), and the quantities' names. The position's points lie inside the segments, evenly between
    its ends, when the space's conditions fix the ends to knots (their rows would only repeat the knots, and
    rounding in the null space would make a knot on a bound a spurious constraint); else they include them."""
    import scipy.sparse as sparse  # here, not at `import planner` (~0.1 s): only the limits QP needs it

    layout = space.layout
    m = space.h.size
    k = np.arange(layout.width)
    blocks, orders = [], []
    for q in ([POSITION] if position else []) + [q for q in QUANTITIES if q in limits]:
        if q == POSITION and space.knot_positions is not None:
            tau = np.linspace(0.0, 1.0, COLLOCATION_POINTS + 2)[1:-1]
        else:
            tau = np.linspace(0.0, 1.0, COLLOCATION_POINTS)
        r = ORDER[q]
        w = falling(k, r)[None, :] * tau[:, None] ** np.maximum(k - r, 0)[None, :]  # (P, width)
        seg = np.repeat(np.arange(m), COLLOCATION_POINTS)
        vals = w[np.tile(np.arange(COLLOCATION_POINTS), m)] / space.h[seg][:, None] ** r
        vals = np.where(k[None, :] <= layout.degrees[seg][:, None], vals, 0.0)
        cols = layout.offsets[seg][:, None] + k[None, :]
        row_index = np.repeat(np.arange(seg.size), layout.width)
        blocks.append(sparse.csr_matrix((vals.ravel(), (row_index, cols.ravel())), shape=(seg.size, layout.n_vars)))
        orders.append(q)
    return sparse.vstack(blocks, format="csr"), orders
