"""4-3-4 pick-and-place (seed 000): lift-off quartic, travel cubic, set-down quartic.

14 coefficients per joint from 14 conditions: start and end states (position, velocity, acceleration),
positions at t1 and t2 on both sides, and velocity/acceleration continuity at t1 and t2. This direct
method has no trouble with repeated positions (q0 = q1, q2 = qf), where the closed form of seed 000 does.
"""
from __future__ import annotations

from ..qp import CoefficientSpace
from ..schema import FourThreeFourProblem


def solve(problem: FourThreeFourProblem):
    space = CoefficientSpace(problem.knot_times, [4, 3, 4], problem.dof, structure=("four_three_four",))
    space.through_knots(problem.knot_positions, continuity=2)  # the positions at both ends of each segment, C2 at t1 and t2
    space.condition(0, 0, 1, problem.start_velocity)
    space.condition(0, 0, 2, problem.start_acceleration)
    space.condition(2, 1, 1, problem.end_velocity)
    space.condition(2, 1, 2, problem.end_acceleration)
    return space.solve(cost_order=2)
