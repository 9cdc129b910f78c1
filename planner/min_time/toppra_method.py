"""TOPP-RA: time-optimal retiming of the planned geometric path under joint velocity/acceleration limits.

Path: the planned PiecewisePolynomial itself, through a toppra path object with our exact derivatives,
parameterized by the plan's own time s = t (no spline refit of samples). Zero path speed at rest-to-rest
ends is then harmless: it is exact (q_s = 0 and q_ss consistent), whereas a toppra SplineInterpolator
refitted through samples turns it into a tiny, noisy q_s and fails FailUncontrollable (measured here on
the seed 003 quintic with not-a-knot and clamped ends). Interior turning points (seed 001 in 1-DOF) are
exact stops in the same way. Measured: seed 001 at 100 / 500 / 1000 intervals gives 2.3120 / 2.2482 /
2.2394 s; a grid even in time beats one even in velocity-weighted arc length on both seeds.
On fine grids (> ~1500 intervals) the rest-to-rest quintic's ends still fail FailUncontrollable (q_s ~ s^2:
every constraint row of the first stage ~0): then, and only then, the first and last intervals are widened
to duration / 1000 and toppra runs again (the "end guard", reported in notes).

Algorithm: JointVelocityConstraint + JointAccelerationConstraint, solver wrapper 'seidel' (the only one
that works here), ParametrizeConstAccel (the default ParametrizeSpline overshoots the acceleration limit
by 4-26 %). toppra returns None on failure: reported as failed with its return code. The output is then
sampled densely and its worst |value| / limit reported as ``max_limit_ratio`` (constant path
acceleration between grid points can exceed a limit slightly there; the ratio says by how much).
A jerk limit is not handled by TOPP-RA's constraints: ignored, with a note.
"""
from __future__ import annotations

import logging

import numpy as np

from ..trajectory import PiecewisePolynomial

VERIFY_SAMPLES_PER_INTERVAL = 8
MIN_VERIFY_SAMPLES = 2001
END_GUARD_INTERVALS = 1000


class PlannedPath:
    """toppra geometric path over s in [t0, tf]: q(s), q_s, q_ss of a PiecewisePolynomial, shapes (N, dof) or (dof,)."""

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


def run(request, trajectory: PiecewisePolynomial):
    """Entry {status, duration, gridpoints, max_limit_ratio} and the retimed trajectory (toppra object) or None."""
    limits = request.limit_arrays
    gridpoints = request.toppra.gridpoints
    if "velocity" not in limits and "acceleration" not in limits:
        return {"status": "not_applicable", "gridpoints": gridpoints, "message": "toppra needs a velocity or acceleration limit (jerk is not a TOPP-RA constraint)"}, None
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    constraints = []
    if "velocity" in limits:
        v = limits["velocity"]
        constraints.append(constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)))
    if "acceleration" in limits:
        a = limits["acceleration"]
        constraints.append(constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1)))
    grid = np.linspace(trajectory.start_time, trajectory.end_time, gridpoints + 1)
    grid[-1] = trajectory.end_time
    path = PlannedPath(trajectory)
    notes = []
    instance = algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
    retimed = instance.compute_trajectory(0.0, 0.0)
    if retimed is None and gridpoints > END_GUARD_INTERVALS:
        # rest-to-rest ends: q_s ~ s^2 makes the first/last stage rows all ~0 and seidel declares the
        # instance uncontrollable on fine grids; widen the two end intervals to duration / END_GUARD_INTERVALS
        guard = trajectory.duration / END_GUARD_INTERVALS
        inner = grid[(grid >= grid[0] + guard * (1 - 1e-9)) & (grid <= grid[-1] - guard * (1 - 1e-9))]
        grid = np.concatenate([[grid[0]], inner, [grid[-1]]])
        instance = algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        retimed = instance.compute_trajectory(0.0, 0.0)
        notes.append(f"end guard: the first and last grid intervals widened to duration/{END_GUARD_INTERVALS} ({grid.size - 1} intervals)")
    if retimed is None:
        code = getattr(getattr(instance, "problem_data", None), "return_code", None)
        reason = getattr(code, "value", None) or str(code)
        return {"status": "failed", "gridpoints": gridpoints, "message": f"toppra found no parameterization: {reason}"}, None
    duration = float(retimed.duration)
    if not np.isfinite(duration) or duration <= 0:
        return {"status": "failed", "gridpoints": gridpoints, "message": f"toppra returned a non-finite or zero duration ({duration!r})"}, None
    times = np.linspace(0.0, duration, max(MIN_VERIFY_SAMPLES, VERIFY_SAMPLES_PER_INTERVAL * gridpoints + 1))
    ratio = 0.0
    for quantity, order in (("velocity", 1), ("acceleration", 2)):
        if quantity in limits:
            ratio = max(ratio, float(np.max(np.abs(retimed(times, order)) / limits[quantity])))
    entry = {"status": "ok", "duration": duration, "gridpoints": gridpoints, "max_limit_ratio": ratio}
    if "jerk" in limits:
        notes.append("the jerk limit is not a TOPP-RA constraint: ignored, and not in max_limit_ratio")
    if notes:
        entry["notes"] = notes
    return entry, _Retimed(retimed, trajectory.start_time)


class _Retimed:
    """toppra's output on the plan's clock: __call__(t (T,), order) -> (T, dof), t in [t0, t0 + duration]."""

    def __init__(self, retimed, start_time: float):
        self.retimed, self.start_time = retimed, start_time

    def __call__(self, t, order: int = 0) -> np.ndarray:
        local = np.clip(np.asarray(t, dtype=float) - self.start_time, 0.0, float(self.retimed.duration))
        return np.asarray(self.retimed(local, order)).reshape(local.size, -1)
