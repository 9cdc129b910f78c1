"""Via-point spline (seed 004): degree 3 (C2) or 5 (C4) through start, vias and goal.

Conditions: both end positions of every segment, continuity of derivatives 1..degree-1 at the vias, and
the boundary velocities/accelerations that are given. Those left free (null) become the QP's decision
variables, chosen by the cost (`minimize`) and, with `enforce_limits`, by the limit inequalities too.
"""
from __future__ import annotations

from ..qp import CoefficientSpace
from ..schema import ViaPointsProblem

BOUNDARY = {  # field: (segment end, tau, derivative order)
    "start_velocity": ("first", 0, 1),
    "end_velocity": ("last", 1, 1),
    "start_acceleration": ("first", 0, 2),
    "end_acceleration": ("last", 1, 2),
}


def solve(problem: ViaPointsProblem):
    q, dof, degree = problem.knot_positions, problem.dof, problem.degree
    m = q.shape[0] - 1
    state = problem.boundary_state()
    free = tuple(state[f] is None for f in BOUNDARY)
    space = CoefficientSpace(problem.knot_times, degree, dof, structure=("via_points", m, degree, free))
    space.through_knots(q, continuity=degree - 1)
    missing = (degree + 1) * m - (2 * m + (degree - 1) * (m - 1) + free.count(False))
    for field, (end, tau, order) in BOUNDARY.items():
        segment = 0 if end == "first" else m - 1
        if state[field] is not None:
            space.condition(segment, tau, order, state[field])
        elif missing > 0:  # a free boundary value: a decision variable of the QP
            space.condition(segment, tau, order, None)
            missing -= 1
    if problem.enforce_limits:
        return space.solve_with_limits(problem.cost_order, problem.limit_arrays, problem.qp_solver)
    return space.solve(problem.cost_order)
