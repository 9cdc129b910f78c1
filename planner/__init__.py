"""Joint-space trajectory planning: the seed problem families as coefficient-space QPs, exact analysis.

    >>> import planner
    >>> planner.plan({"method": "cubic_spline", "times": [1, 2, 2.5, 4], "positions": [45, 90, -45, 45]})

``plan(body)`` returns contract v1 of POST /v1/plan (see README). Errors are typed (planner.errors).
"""
from .errors import InfeasibleProblem, InvalidProblem, PlannerError, SolverFailure, SolverTimeout
from .plan import parse_problem, plan, solve_problem
from .qp import warm_up
from .trajectory import PiecewisePolynomial

__all__ = [
    "plan",
    "parse_problem",
    "solve_problem",
    "warm_up",
    "PiecewisePolynomial",
    "PlannerError",
    "InvalidProblem",
    "InfeasibleProblem",
    "SolverFailure",
    "SolverTimeout",
]
