"""The problem families, one file each. Each exposes ``solve(problem) -> (PiecewisePolynomial, solver_info)``."""
from . import cubic_spline, four_three_four, quintic, via_points

SOLVERS = {
    "four_three_four": four_three_four.solve,
    "cubic_spline": cubic_spline.solve,
    "quintic": quintic.solve,
    "via_points": via_points.solve,
}
