"""Trajectory planning: problem families as coefficient-space QPs and closed-form profiles, with exact analysis; robots and task-space paths.

    >>> import planner
    >>> plan = planner.cubic_spline([1, 2, 2.5, 4], [45, 90, -45, 45], limits={"velocity": 250, "acceleration": 1000})
    >>> plan.peaks["velocity"]            # (signed values (dof,), instants (dof,)): -308.11 at t = 2.272
    >>> plan.time_scaling.factor          # 1.2324: the minimal uniform time scaling to the limits
    >>> plan.trajectory(2.0, nu=1)        # the velocity at t = 2 s, shape (dof,)
    >>> planner.plan(body)                # the JSON of POST /v1/plan for a dict body

``solve(body) -> Plan`` for a dict body (or a validated problem); ``plan(body) -> dict`` is its JSON.
One named constructor per family (``four_three_four``, ``cubic_spline``, ``quintic``, ``via_points``: the
registry ``planner.families.FAMILIES``) takes the same fields as the JSON body. Errors are typed
(``planner.errors``). Minimum time: ``planner.min_time``. Many bodies on a Dask cluster: ``planner.batch(bodies,
fields=[...])``, an iterator of items in input order (``planner.batching.run_file`` for JSON-lines files).
"""

from .errors import InfeasibleProblem, InvalidProblem, PlannerError, ShapeNotSupported, SolverFailure, SolverTimeout
from .families import FAMILIES
from .families.family import constructor as _constructor
from .plan import KnotStates, Peaks, Plan, parse_problem, plan, solve, solve_problem, warm_up
from .trajectory import PiecewisePolynomial, TimeOutOfRange


def task_plan(body):
    """Plan a task-space path for a robot (``planner.task.task_plan``): a TaskPlan, whose ``response()`` is the JSON of
    POST /v1/task-plan. Imported on first use: it loads Pinocchio."""
    from .task import task_plan as plan_task

    return plan_task(body)


def __getattr__(name: str):
    """``planner.batch``: ``planner.batching.batch``, imported on first use so ``import planner`` never loads Dask."""
    if name == "batch":
        from .batching import batch

        return batch
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


for _name, _family in FAMILIES.items():  # the named constructors: planner.cubic_spline(times, positions, ...) and so on
    globals()[_name] = _constructor(_family, _family.positional)

__all__ = [
    "solve",
    "plan",
    "Plan",
    "Peaks",
    "KnotStates",
    *FAMILIES,
    "parse_problem",
    "solve_problem",
    "warm_up",
    "PiecewisePolynomial",
    "TimeOutOfRange",
    "task_plan",
    "batch",
    "FAMILIES",
    "PlannerError",
    "InvalidProblem",
    "InfeasibleProblem",
    "ShapeNotSupported",
    "SolverFailure",
    "SolverTimeout",
]
