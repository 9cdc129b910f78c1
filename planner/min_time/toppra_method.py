"""TOPP-RA: time-optimal retiming of the planned geometric path under joint velocity/acceleration limits.

Path: the planned PiecewisePolynomial itself, in the normalized units of ``normalization`` (positions
(q - q0) / c_j, path parameter s = planned time / 2^e ~ O(1)), through a toppra path object with our exact
derivatives (no spline refit of samples). Zero path speed at rest-to-rest ends is then harmless: it is
exact (q_s = 0 and q_ss consistent), whereas a toppra SplineInterpolator refitted through samples turns
it into a tiny, noisy q_s and fails FailUncontrollable (a rest-to-rest quintic). The grid is even in the
plan's time (docs/design-decisions.md, "TOPP-RA is certified ..."). On fine grids the rest-to-rest quintic's
ends still fail FailUncontrollable (q_s ~ s^2): then, and only then, the first and last intervals are
widened to duration / 1000 and toppra runs again (the "end guard", reported in notes).

Algorithm: JointVelocityConstraint + JointAccelerationConstraint, solver wrapper 'seidel' (the only one
that works here), ParametrizeConstAccel (the default ParametrizeSpline overshoots the acceleration limit
by 4-26 %). toppra returns None on failure: reported as failed with its return code.

Verification, exact: with ParametrizeConstAccel the path acceleration s'' is constant between grid
points, so s(t) is a quadratic in t and q(s(t)) a polynomial in t (degree 2 x the plan's). The retimed
motion is rebuilt here as a PiecewisePolynomial (``constant_acceleration_motion``: pieces split at the
grid points and the path's breaks) and its peaks are exact. Constraints hold at the grid points only, so
between them the profile can exceed a limit: the profile is then certified by uniform time scaling, k = max over velocity and
acceleration of ratio^(1/r), and ``duration`` is the certified k x ``raw_duration``.
A jerk limit is not a TOPP-RA constraint (its acceleration jumps at every grid point): with one the
method is not_applicable, and its duration under the limits it honours is ``duration_ignoring_jerk``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from math import comb

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..caps import CAPS
from ..errors import SolverFailure
from ..limits import ratio_within
from ..trajectory import PiecewisePolynomial
from ..types import StrictInt
from .method import MethodContext, MethodResult, MinTimeMethod
from .normalization import Normalization, certification_factor, limit_ratios

END_GUARD_INTERVALS = 1000
HONOURED = ("velocity", "acceleration")
DEFAULT_GRIDPOINTS = 1000
"""Grid intervals by default (the measured trade of accuracy and time: docs/design-decisions.md)."""


class ToppraOptions(BaseModel):
    """TOPP-RA options."""

    model_config = ConfigDict(extra="forbid")
    gridpoints: StrictInt = Field(
        DEFAULT_GRIDPOINTS,
        ge=10,
        le=CAPS.max_toppra_gridpoints,
        description="Number N of path grid intervals (N + 1 grid points, toppra's stages), evenly spaced in the plan's time.",
    )


class PlannedPath:
    """toppra geometric path over s in [s0, sf]: q(s), q_s, q_ss of a PiecewisePolynomial, shapes (N, dof) or (dof,)."""

    def __init__(self, trajectory: PiecewisePolynomial):
        self.trajectory = trajectory

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        scalar = np.ndim(path_positions) == 0
        s = np.clip(np.atleast_1d(np.asarray(path_positions, dtype=float)), self.trajectory.start_time, self.trajectory.end_time)
        values = self.trajectory(s, order)
        return values[0] if scalar else values

    @property
    def dof(self) -> int:
        return self.trajectory.dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.trajectory.start_time, self.trajectory.end_time])

    @property
    def waypoints(self):
        return None

    def eval(self, s):
        return self(s, 0)

    def evald(self, s):
        return self(s, 1)

    def evaldd(self, s):
        return self(s, 2)


@dataclass
class Retiming:
    """One TOPP-RA solve in normalized units: the exact retimed motion, toppra's own output object, notes."""

    motion: PiecewisePolynomial
    toppra_output: object
    gridpoints: np.ndarray
    path_velocities: np.ndarray
    notes: list


def retime(trajectory: PiecewisePolynomial, normalization: Normalization, gridpoints: int) -> Retiming:
    """TOPP-RA on the planned path in normalized units; raises SolverFailure when toppra finds no parameterization.
    gridpoints: intervals of the grid."""
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    limits = normalization.limits
    constraints = []
    if "velocity" in limits:
        v = limits["velocity"]
        constraints.append(constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)))
    if "acceleration" in limits:
        a = limits["acceleration"]
        constraints.append(constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1)))
    path_trajectory = normalization.path(trajectory)
    intervals = gridpoints
    grid = np.linspace(path_trajectory.start_time, path_trajectory.end_time, intervals + 1)
    grid[-1] = path_trajectory.end_time
    path = PlannedPath(path_trajectory)
    notes = []
    instance = algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
    output = instance.compute_trajectory(0.0, 0.0)
    if output is None and intervals > END_GUARD_INTERVALS:
        # rest-to-rest ends: q_s ~ s^2 makes the first/last stage rows all ~0 and seidel declares the
        # instance uncontrollable on fine grids; widen the two end intervals to duration / END_GUARD_INTERVALS
        guard = path_trajectory.duration / END_GUARD_INTERVALS
        inner = grid[(grid >= grid[0] + guard * (1 - 1e-9)) & (grid <= grid[-1] - guard * (1 - 1e-9))]
        grid = np.concatenate([[grid[0]], inner, [grid[-1]]])
        instance = algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        output = instance.compute_trajectory(0.0, 0.0)
        notes.append(f"end guard: the first and last grid intervals widened to duration/{END_GUARD_INTERVALS} ({grid.size - 1} intervals)")
    if output is None:
        code = getattr(getattr(instance, "problem_data", None), "return_code", None)
        raise SolverFailure(f"toppra found no parameterization: {getattr(code, 'value', None) or code}")
    data = instance.problem_data
    gridpoints, velocities = np.asarray(data.gridpoints, dtype=float), np.asarray(data.sd_vec, dtype=float)
    return Retiming(constant_acceleration_motion(path_trajectory, gridpoints, velocities), output, gridpoints, velocities, notes)


def knot_timing(retiming: Retiming, path: PiecewisePolynomial, orders: int) -> tuple[np.ndarray, np.ndarray]:
    """When and how the retimed motion passes the path's knots: (times (m+1,) from 0, states (orders, m+1, dof)
    positions, velocities, ... there), in the normalized units of the retiming (path: the planned path in toppra's
    path parameter, normalization.path). Times from toppra's own constant path acceleration between grid points;
    positions are the path's knots; a derivative that jumps at a grid point (the acceleration) is the mean of both sides."""
    s, sd = retiming.gridpoints, retiming.path_velocities
    ds = np.diff(s)
    u = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / ds
    grid_times = np.concatenate([[0.0], np.cumsum(2.0 * ds / (sd[:-1] + sd[1:]))])
    knots = np.clip(path.breaks, s[0], s[-1])
    i = np.clip(s.searchsorted(knots, side="right") - 1, 0, ds.size - 1)
    d = knots - s[i]
    speed = np.sqrt(np.maximum(sd[i] ** 2 + 2.0 * u[i] * d, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        times = grid_times[i] + np.where(d > 0, 2.0 * d / (sd[i] + speed), 0.0)
    motion = retiming.motion
    times = np.clip(times, motion.start_time, motion.end_time)
    times[0], times[-1] = motion.start_time, motion.end_time
    states = np.empty((orders, times.size, path.dof))
    states[0] = path.knot_values(0)
    for r in range(1, orders):
        left = motion(np.clip(times - 1e-12 * motion.duration, motion.start_time, motion.end_time), r)
        right = motion(np.clip(times + 1e-12 * motion.duration, motion.start_time, motion.end_time), r)
        states[r] = 0.5 * (left + right)
    return times, states


def run(context: MethodContext) -> MethodResult:
    """Entry {status, duration, raw_duration, gridpoints, max_limit_ratio, raw_max_limit_ratio, ...} and the
    certified retimed trajectory in the request's units (or None). The request's units are the context's;
    with a jerk limit toppra gets its own, from the velocity and acceleration limits alone."""
    request = context.request
    return time_path(context.trajectory, request.limit_arrays, request.toppra.gridpoints, context.normalization)


def along_path(path: PiecewisePolynomial, limits: dict, options: ToppraOptions) -> MethodResult:
    """``time_path`` of a path given as geometry alone (its parameter is no time), in units of its own."""
    return time_path(path, limits, options.gridpoints, Normalization.of(path, limits))


def time_path(trajectory: PiecewisePolynomial, given: dict, gridpoints: int, normalization: Normalization) -> MethodResult:
    """TOPP-RA from rest to rest along the geometric path of ``trajectory`` under the limits ``given``
    ({quantity: (dof,)}, the request's units), certified exactly; normalization: the shared units of ``given``."""
    honoured = [q for q in HONOURED if q in given]
    if not honoured:
        return MethodResult(
            {
                "status": "not_applicable",
                "gridpoints": gridpoints,
                "message": "toppra needs a velocity or acceleration limit (jerk is not a TOPP-RA constraint)",
            }
        )
    if "jerk" in given:  # the time unit from the limits toppra honours (the jerk's uniform time can be far longer)
        normalization = Normalization.of(trajectory, {q: given[q] for q in honoured})
    limits = normalization.limits
    retiming = retime(trajectory, normalization, gridpoints)
    raw = retiming.motion
    raw_ratios = limit_ratios(raw, {q: limits[q] for q in honoured})
    k = certification_factor(raw_ratios)  # 1 when every ratio is within the tolerance already
    certified = raw.scale_time(k) if k > 1 else raw
    ratio = normalization.limit_ratio(certified, honoured)
    raw_duration, duration = normalization.duration(raw.duration), normalization.duration(certified.duration)
    notes = list(retiming.notes)
    if k > 1:
        worst = max(raw_ratios, key=raw_ratios.get)
        notes.append(
            f"toppra's profile exceeds the {worst} limit by {100 * (raw_ratios[worst] - 1):.3g} % between grid points (exact check): "
            f"its time is scaled by {k:.9g} to certify it"
        )
    entry = {
        "gridpoints": gridpoints,
        "raw_duration": raw_duration,
        "raw_max_limit_ratio": max(raw_ratios.values()),
        "max_limit_ratio": ratio,
    }
    if not ratio_within(ratio):
        return MethodResult({"status": "failed", **entry, "message": f"the certified profile is still {ratio:.6g} x a limit (exact check)"})
    if "jerk" in given:
        entry = {
            "status": "not_applicable",
            **entry,
            "duration_ignoring_jerk": duration,
            "message": "TOPP-RA cannot honour the jerk limit (its acceleration jumps at every grid point); "
            "duration_ignoring_jerk is its certified duration under the velocity and acceleration limits alone",
        }
    else:
        entry = {"status": "ok", "duration": duration, **entry}
    if notes:
        entry["notes"] = notes
    return MethodResult(entry, normalization.restore(certified))


METHOD = MinTimeMethod(
    "toppra",
    run,
    summary="TOPP-RA time-optimal retiming of the same path under the velocity and acceleration limits, rebuilt "
    "exactly and certified by uniform time scaling where it exceeds a limit between grid points",
    Options=ToppraOptions,
    same_path=True,
    details=lambda entry: [f"gridpoints {entry['gridpoints']}"] if "gridpoints" in entry else [],
    colour="#1f77b4",
    along_path=along_path,
)


def constant_acceleration_motion(path: PiecewisePolynomial, gridpoints: np.ndarray, velocities: np.ndarray) -> PiecewisePolynomial:
    """The exact motion q(s(t)) of ParametrizeConstAccel: path s -> q (a PiecewisePolynomial over the path
    parameter), grid s_0..s_N (N+1,) and path speeds ds/dt there (N+1,). Between grid points d2s/dt2 is
    constant, u_i = (sd_{i+1}^2 - sd_i^2) / (2 (s_{i+1} - s_i)), reached in dt_i = 2 (s_{i+1} - s_i) / (sd_i + sd_{i+1})
    (toppra's own formulas). Returns a PiecewisePolynomial from t = 0, one piece per grid interval and path
    segment overlap, of degree 2 x the path's."""
    s, sd = gridpoints, velocities
    ds = np.diff(s)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / ds
        dt = 2.0 * ds / (sd[:-1] + sd[1:])
    if not (np.all(np.isfinite(dt)) and np.all(dt > 0) and np.all(np.isfinite(u))):
        raise SolverFailure("toppra's parameterization stops between two grid points (zero path speed at both): no finite duration")
    grid_times = np.concatenate([[0.0], np.cumsum(dt)])
    inner = path.breaks[1:-1]
    inner = inner[(inner > s[0]) & (inner < s[-1]) & ~np.isin(inner, s)]
    cuts = np.concatenate([s, inner])
    order = np.argsort(cuts, kind="stable")
    cuts = cuts[order]
    on_grid = order < s.size
    # time at each cut: grid points exactly, path breaks inside interval i by s_i + sd_i tau + u_i tau^2 / 2 = cut
    i = np.clip(s.searchsorted(cuts, side="right") - 1, 0, ds.size - 1)
    d = cuts - s[i]
    speed = np.sqrt(np.maximum(sd[i] ** 2 + 2.0 * u[i] * d, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(d > 0, 2.0 * d / (sd[i] + speed), 0.0)
    times = np.where(on_grid, grid_times[np.minimum(s.searchsorted(cuts), s.size - 1)], grid_times[i] + tau)
    keep = np.concatenate([[True], np.diff(times) > 0])
    cuts, times = cuts[keep], times[keep]
    a_path, b_path = cuts[:-1], cuts[1:]
    middle = 0.5 * (a_path + b_path)
    interval = np.clip(s.searchsorted(middle, side="right") - 1, 0, ds.size - 1)
    segment = path.breaks[1:-1].searchsorted(middle, side="right")
    h = np.diff(times)
    start_speed = sd[interval] + u[interval] * (times[:-1] - grid_times[interval])  # ds/dt at each piece's start
    length = path.intervals[segment]
    alpha = (a_path - path.breaks[segment]) / length  # path tau at the piece's start
    beta = start_speed * h / length  # path tau(lambda) = alpha + beta lambda + gamma lambda^2, lambda in [0, 1]
    gamma = 0.5 * u[interval] * h * h / length
    coefficients = _compose(path.coefficients[segment], alpha, beta, gamma)
    return PiecewisePolynomial(times, coefficients)


def _compose(coefficients: np.ndarray, alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """Ascending coefficients in lambda of p(alpha + beta lambda + gamma lambda^2) for polynomials p (P, dof, n)
    and (P,) alpha, beta, gamma: (P, dof, 2n - 1). First re-centred at alpha (Taylor coefficients, the same
    arithmetic as Horner), then composed with y = lambda (beta + gamma lambda), which has no constant term,
    so no term cancels another."""
    pieces, dof, n = coefficients.shape
    taylor = np.zeros_like(coefficients)
    powers = alpha[:, None] ** np.arange(n)  # (P, n)
    for k in range(n):
        for m in range(k, n):
            taylor[:, :, k] += comb(m, k) * coefficients[:, :, m] * powers[:, m - k, None]
    out = np.zeros((pieces, dof, 2 * n - 1))
    beta_powers = beta[:, None] ** np.arange(n)
    gamma_powers = gamma[:, None] ** np.arange(n)
    for k in range(n):  # d_k lambda^k (beta + gamma lambda)^k = d_k sum_j C(k, j) beta^(k-j) gamma^j lambda^(k+j)
        for j in range(k + 1):
            out[:, :, k + j] += taylor[:, :, k] * (comb(k, j) * beta_powers[:, k - j] * gamma_powers[:, j])[:, None]
    return out
