"""Interpolating cubic spline (seed 001): C2 through N timed knots; clamped, natural or periodic ends.

4 coefficients per segment; conditions: both end positions of every segment, velocity and acceleration
continuity at interior knots, and two end conditions. Written in its knot states (positions and
velocities), only the acceleration continuity and the end conditions are left to solve: a tridiagonal
system for large N (cyclic for periodic ends).
"""
from __future__ import annotations

from ..qp import CoefficientSpace
from ..schema import CubicSplineProblem


def solve(problem: CubicSplineProblem):
    q, dof = problem.knot_positions, problem.dof
    m = q.shape[0] - 1
    space = CoefficientSpace(problem.knot_times, 3, dof, structure=("cubic_spline", m, problem.boundary))
    space.through_knots(q, continuity=2)
    if problem.boundary == "clamped":
        space.condition(0, 0, 1, problem.start_velocity)
        space.condition(m - 1, 1, 1, problem.end_velocity)
    elif problem.boundary == "natural":
        space.condition(0, 0, 2, 0.0)
        space.condition(m - 1, 1, 2, 0.0)
    else:  # periodic: velocity and acceleration wrap around
        space.match(m - 1, 1, 0, 0, 1)
        space.match(m - 1, 1, 0, 0, 2)
    return space.solve(cost_order=2)
