"""Quintic between two full states (seeds 002 and 003): position, velocity and acceleration at both ends."""
from __future__ import annotations

from ..qp import CoefficientSpace
from ..schema import QuinticProblem


def solve(problem: QuinticProblem):
    dof = problem.dof
    space = CoefficientSpace(problem.knot_times, 5, dof, structure=("quintic",))
    for tau, name in ((0, "start"), (1, "goal")):
        state = getattr(problem, name)
        space.condition(0, tau, 0, problem.knot_positions[tau])
        space.condition(0, tau, 1, state.velocity)
        space.condition(0, tau, 2, state.acceleration)
    return space.solve(cost_order=3)
