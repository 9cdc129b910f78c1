"""Quintic between two full states (seeds 002 and 003): position, velocity and acceleration at both ends."""
from __future__ import annotations

from ..qp import CoefficientSpace
from ..schema import QuinticProblem


def solve(problem: QuinticProblem):
    q = problem.knot_positions
    space = CoefficientSpace(problem.knot_times, 5, problem.dof, structure=("quintic",))
    for tau, state in ((0, problem.start), (1, problem.goal)):
        space.condition(0, tau, 0, q[tau])
        space.condition(0, tau, 1, state.velocity)
        space.condition(0, tau, 2, state.acceleration)
    return space.solve(cost_order=3)
