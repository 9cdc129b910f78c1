"""Interpolating cubic spline (seed 001): C2 through N timed knots; clamped, natural or periodic ends.

4 coefficients per segment; conditions: both end positions of every segment, velocity and acceleration
continuity at interior knots, and two end conditions. The matrix is banded, so large N is one sparse LU.
"""
from __future__ import annotations

import numpy as np

from ..qp import CoefficientSpace
from ..schema import CubicSplineProblem, broadcast


def solve(problem: CubicSplineProblem):
    q, dof = problem.knot_positions, problem.dof
    m = q.shape[0] - 1
    segments = np.arange(m)
    space = CoefficientSpace(problem.knot_times, 3, dof, structure=("cubic_spline", m, problem.boundary))
    space.condition(segments, 0, 0, q[:-1])
    space.condition(segments, 1, 0, q[1:])
    for order in (1, 2):
        space.match(segments[:-1], 1, segments[1:], 0, order)
    if problem.boundary == "clamped":
        space.condition(0, 0, 1, broadcast("start_velocity", problem.start_velocity, dof))
        space.condition(m - 1, 1, 1, broadcast("end_velocity", problem.end_velocity, dof))
    elif problem.boundary == "natural":
        space.condition(0, 0, 2, np.zeros(dof))
        space.condition(m - 1, 1, 2, np.zeros(dof))
    else:  # periodic: velocity and acceleration wrap around
        space.match(m - 1, 1, 0, 0, 1)
        space.match(m - 1, 1, 0, 0, 2)
    return space.solve(cost_order=2)
