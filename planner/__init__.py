"""Trajectory planning: problem families as coefficient-space QPs and closed-form profiles, with exact analysis; robots and task-space paths.

    >>> import planner
    >>> plan = planner.cubic_spline([1, 2, 2.5, 4], [45, 90, -45, 45], limits={"velocity": 250, "acceleration": 1000})
    >>> plan.peaks["velocity"]            # (signed values (dof,), instants (dof,)): -308.11 at t = 2.272
    >>> plan.time_scaling.factor          # 1.2324: the minimal uniform time scaling to the limits
    >>> plan.trajectory(2.0, nu=1)        # the velocity at t = 2 s, shape (dof,)
    >>> planner.plan(body)                # the JSON of POST /v1/plan for a dict body

``solve(body) -> Plan`` for a dict body (or a validated problem); ``plan(body) -> dict`` is its JSON
(``planner.contract.response``, plus ``task_space`` by ``planner.task.forward.plan_response`` for a body with a
robot); ``solve_problem(problem)`` the same with numpy arrays for the large fields. One named constructor per family
of the registry ``planner.families.FAMILIES``, built here (``planner.cubic_spline(times, positions, ...)``,
``planner.trapezoidal(positions, ...)``, ...), takes the same fields as the JSON body. Errors are typed
(``planner.errors``). Minimum time: ``planner.min_time``. Many bodies on a Dask cluster: ``planner.batch(bodies,
fields=[...])``, an iterator of items in input order (``planner.batch.run_file`` for JSON-lines files).

Output formats (``planner.formats``). To add a media type of the answer (say ``xlsx``, a table of the samples):

1. add ``"xlsx": Format(media_type, encode, summary, samples_only=True)`` to ``FORMATS`` in planner/formats.py,
   ``encode(response, joint_names) -> bytes | str`` (a samples-only format reads ``response["samples"]`` in a
   ``columns`` layout);
2. nothing else: ``?format=`` takes the registry's names (``api.responses.FormatName``), ``Accept`` negotiates its
   media type (``api.responses.requested_format``), POST /v1/plan and /v1/task-plan answer it with the encoder, and
   POST /v1/min-time refuses a samples-only format with a 422 (``api.responses.refuse_format``); give it an example
   in the routes' ``responses=`` (api/routes/plan.py, api/routes/task_plan.py) for the docs.

To add a layout of the JSON ``samples`` (a ``profile_format``): add ``"<name>": ProfileFormat(summary, encode)`` to
``PROFILE_FORMATS`` (``encode(times, sampled, start, joint_names, lists)``) and name it in the description of
``OutputOptions.profile_format``; the body's Literal, the plan response, the batch's plan items and the refusal of a
samples-only format without a ``columns`` layout follow from the registry. A new request field that shapes the
output only goes to ``OutputOptions`` (flat in ``planner.schema.Problem`` too; in
``planner.min_time.schema.PLAN_ONLY_FIELDS`` when min-time has no use for it).
"""

import inspect as _inspect
from collections.abc import Callable as _Callable

import numpy as _np

from . import contract as _contract
from . import messages as _messages
from .errors import InfeasibleProblem, InvalidProblem, PlannerError, ShapeNotSupported, SolverFailure, SolverTimeout
from .families import FAMILIES
from .families.family import Family as _Family
from .min_time import schema as _min_time_schema
from .plan import KnotStates, Peaks, Plan, overflow_is_typed, parse_problem, solve, warm_up
from .plan import solve_guarded as _solve_guarded
from .trajectory import PiecewisePolynomial, TimeOutOfRange

_messages.PLAN_EXTENSIONS[_min_time_schema.MIN_TIME_REQUEST] = _min_time_schema.MIN_TIME_FIELDS  # a min-time option in a plan names its request


def plan(body: dict) -> dict:
    """Solve a plan body and return its response (the contract of POST /v1/plan) as plain JSON types."""
    return _response(parse_problem(body), lists=True)


def solve_problem(problem) -> dict:
    """The response of a validated problem, with numpy arrays for the large fields (orjson serializes them)."""
    return _response(problem, lists=False)


def _response(problem, lists: bool) -> dict:
    """The problem solved (``planner.plan.solve``) and ``planner.contract.response`` of its Plan, under one set of
    floating-point guards; for a problem with a robot ``planner.task.forward.plan_response``, which adds ``task_space``
    (imported here on first use: it loads Pinocchio)."""
    with _np.errstate(over="ignore", invalid="ignore", divide="ignore"), overflow_is_typed():
        result = _solve_guarded(problem)
        if result.problem.robot is None:
            return _contract.response(result, lists=lists, release=True)
        from .task.forward import plan_response

        return plan_response(result, lists=lists, release=True)


def task_plan(body):
    """Plan a task-space path for a robot (``planner.task.task_plan``): a TaskPlan, whose ``response()`` is the JSON of
    POST /v1/task-plan. Imported on first use: it loads Pinocchio."""
    from .task import task_plan as plan_task

    return plan_task(body)


def __getattr__(name: str):
    """``planner.batch``: the batch package, callable as its ``batch`` (``planner.batch(bodies, ...)``), imported on
    first use so ``import planner`` never loads it."""
    if name == "batch":
        import importlib

        return importlib.import_module(f"{__name__}.batch")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _constructor(family: _Family) -> _Callable[..., Plan]:
    """``planner.<family>(*positional, **options) -> Plan``: the family's named constructor.

    Its arguments are the request model's fields (the positional ones, ``family.positional``, first: e.g. times and
    positions), as numbers, lists or numpy arrays; only the options given are set, exactly as if they were a JSON
    body, and the same model validates them. The signature and docstring are the model's."""
    model, positional = family.request_model, family.positional
    fields = {name: info for name, info in model.model_fields.items() if name != "method"}

    def construct(*args, **options):
        if len(args) > len(positional):
            raise TypeError(f"{family.name}() takes {len(positional)} positional arguments ({', '.join(positional)}), got {len(args)}")
        body = {"method": family.name, **dict(zip(positional, args))}
        for name, value in options.items():
            if name in body:
                raise TypeError(f"{family.name}() got {name!r} both as a positional and a keyword argument")
            body[name] = value
        return solve(_contract.to_json_types(body))

    keyword = _inspect.Parameter.KEYWORD_ONLY
    parameters = [_inspect.Parameter(name, _inspect.Parameter.POSITIONAL_OR_KEYWORD) for name in positional]
    parameters += [
        _inspect.Parameter(name, keyword, default=None if info.is_required() else info.get_default(call_default_factory=True))
        for name, info in fields.items()
        if name not in positional
    ]
    construct.__signature__ = _inspect.Signature(parameters)
    construct.__name__ = construct.__qualname__ = family.name
    lines = [
        f"Plan a {family.name} problem: {family.summary}. Returns a planner.Plan.",
        "",
        f"Arguments are the fields of {model.__name__} (the JSON body's, validated by the same model):",
    ]
    lines += [f"    {name}: {info.description or ''}".rstrip() for name, info in fields.items()]
    construct.__doc__ = "\n".join(lines)
    return construct


for _name, _family in FAMILIES.items():  # the named constructors: planner.cubic_spline(times, positions, ...) and so on
    globals()[_name] = _constructor(_family)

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
