"""Minimum time, compared: uniform scaling vs TOPP-RA vs Ruckig vs optimized segment durations.

    >>> from planner.min_time import min_time
    >>> min_time({"method": "cubic_spline", "times": [1, 2, 2.5, 4], "positions": [45, 90, -45, 45],
    ...           "limits": {"velocity": 250, "acceleration": 1000}})["methods"]["toppra"]["duration"]

The body is a plan body with ``limits`` plus optional ``methods``, per-method options and
``include_samples`` (planner.min_time.schema). Response (plain JSON types from ``min_time``)::

    {"method", "dof", "start_time", "planned_duration",
     "baseline": {"duration", "factor", "binding"} | null,          # uniform scaling, always computed
     "methods": {name: {"status": "ok"|"failed"|"not_applicable", "duration" (ok only), "solve_time_s",
                        "same_path", "through_knots", "message" (not ok), "ratio_to_uniform" (ok),
                        "max_limit_ratio", ...,
                        "samples": {"time", "position", "velocity", "acceleration"} (include_samples)}},
     "fastest": name | null,             # the shortest duration among the methods with status ok
     "fastest_same_path": name | null}   # the same among those that keep the planned geometric path

``status: "ok"`` means the method's profile, rebuilt here exactly (a PiecewisePolynomial), is within every
given limit (planner.qp.LIMIT_TOLERANCE, relative) by its exact peaks; a peer's profile over a limit is
certified by uniform time scaling (``raw_duration`` is the peer's own). A method that cannot honour a given
limit (TOPP-RA and jerk) is not_applicable, so never ``fastest``. ``same_path``: uniform scaling and TOPP-RA
keep the planned geometric path; Ruckig leaves it; optimized durations re-plans the same family through the
same knots (``through_knots``), a different curve between them.

The peers see the problem in exact power-of-two units where it is O(1) (planner.min_time.normalization), so
durations are invariant when positions and limits are scaled together; inputs that floating point cannot
carry to 1e-9 (subnormal limits or motions) make every method fail with the reason.

A method that fails (typed planner errors, toppra's None, RuckigError / ValueError, any other exception
of a peer library) is reported ``failed`` with its reason; the others still answer. Number fields are
never NaN or null: a method whose numbers are not finite is reported failed and has no ``duration``.
``time_budget_s`` (solve_min_time) bounds the whole comparison: optimized durations runs last and stops at what
is left of it (anytime), and TOPP-RA and Ruckig are reported failed when nothing is left before they start.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import analysis
from ..contract import to_json_types
from ..errors import PlannerError
from ..limits import DERIVATIVE_NAMES
from ..plan import overflow_is_typed, solve
from ..sampling import sample_times
from ..trajectory import PiecewisePolynomial
from .method import MethodContext, MethodResult, MinTimeMethod
from .methods import BASELINE, METHODS
from .normalization import Normalization
from .schema import MinTimeRequest, parse_min_time

__all__ = ["min_time", "solve_min_time", "parse_min_time", "MinTimeRequest", "METHODS", "MinTimeMethod", "MethodContext", "MethodResult"]


def min_time(body: dict, time_budget_s: float | None = None) -> dict:
    """Validate a min-time body of a joint plan and compare the methods; plain JSON types. Raises InvalidProblem
    on a bad body. A task-plan body's minimum time along its task path is ``planner.task.min_time.min_time``
    (which takes both shapes, as POST /v1/min-time and the min-time batches do)."""
    return to_json_types(solve_min_time(parse_min_time(body), time_budget_s=time_budget_s))


def _guarded(method: MinTimeMethod, context: MethodContext) -> tuple[MethodResult, float]:
    """(result, solve_time_s) of one method; its failures become a failed entry."""
    started = time.perf_counter()
    try:
        result = method.run(context)
    except PlannerError as error:
        result = MethodResult({"status": "failed", "message": error.message})
    except Exception as error:  # peers: RuckigError, ValueError (-101), toppra internals, numerical errors
        result = MethodResult({"status": "failed", "message": f"{type(error).__name__}: {str(error).strip() or 'no message'}"})
    return result, time.perf_counter() - started


def _finite(value) -> bool:
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "fc" or bool(np.isfinite(value).all())
    if isinstance(value, float):
        return math.isfinite(value)
    return True


NO_TIME_LEFT = "no time left in the request budget"
STATIONARY = "the planned motion is stationary: there is no minimum time to find"


def solve_min_time(request, time_budget_s: float | None = None) -> dict:
    """Compare the requested methods on a validated request (or a body, validated here: the service sends a body whose URDF
    robot the server left pending); the response holds numpy arrays.

    time_budget_s: seconds the whole comparison may take (the serving deadline), None for no bound."""
    if isinstance(request, dict):
        request = parse_min_time(request)
    with overflow_is_typed():
        return _solve_min_time(request, time_budget_s)


def _solve_min_time(request, time_budget_s: float | None) -> dict:
    deadline = None if time_budget_s is None else time.perf_counter() + time_budget_s
    trajectory = solve(request, time_scaling="none").trajectory  # checked finite by solve
    refused, normalization = None, None
    try:  # units every method shares; when the numbers cannot be carried exactly, every method says why
        normalization = Normalization.of(trajectory, request.limit_arrays)
    except PlannerError as error:
        refused = error.message
    except (ArithmeticError, ValueError) as error:
        refused = f"the problem's units cannot be normalized: {type(error).__name__}: {error}"
    results: dict[str, tuple[MethodResult, float]] = {}
    context = MethodContext(request, trajectory, normalization, deadline=deadline)
    if refused is None:
        results[BASELINE] = _guarded(METHODS[BASELINE], context)
        baseline = results[BASELINE][0]
        if baseline.entry["status"] == "ok":
            context = MethodContext(request, trajectory, normalization, baseline=baseline.profile, deadline=deadline)
        # the anytime methods last, with what the others leave of the budget; answered in the requested order
        for name in sorted(request.method_list, key=lambda name: METHODS[name].anytime):
            if name in results:
                continue
            if normalization.stationary:  # any duration moves it: toppra and ruckig would answer ~0 s
                results[name] = MethodResult({"status": "not_applicable", "message": STATIONARY}), 0.0
            elif context.remaining_s() is not None and context.remaining_s() <= 0:
                results[name] = MethodResult({"status": "failed", "message": NO_TIME_LEFT}), 0.0
            else:
                results[name] = _guarded(METHODS[name], context)
    baseline_entry = results[BASELINE][0].entry if refused is None else {"status": "failed", "message": refused}
    uniform_duration = baseline_entry.get("duration") if baseline_entry["status"] == "ok" else None
    methods = {}
    for name in request.method_list:
        result, seconds = results.get(name, (MethodResult({"status": "failed", "message": refused}), 0.0))
        entry = {**result.entry, "solve_time_s": seconds}
        if entry["status"] == "ok" and isinstance(result.profile, PiecewisePolynomial):
            outside = analysis.position_check(result.profile, request.position_bounds)
            if outside:  # each method checks velocity to jerk itself; positions are checked here, for all of them
                message = f"{analysis.position_message(outside[0])}: its motion leaves the position bounds"
                entry = {"status": "failed", "message": message, "solve_time_s": seconds}
        if entry["status"] == "ok":
            if uniform_duration:
                entry["ratio_to_uniform"] = entry["duration"] / uniform_duration
            if request.include_samples and result.profile is not None:
                entry["samples"] = _samples(request, result.profile, trajectory.start_time, entry["duration"])
        if not _finite(entry):
            entry = {"status": "failed", "message": "the method returned non-finite numbers", "solve_time_s": seconds}
        if entry["status"] != "ok":
            entry.pop("duration", None)
        through_knots = METHODS[name].through_knots(context)
        methods[name] = {**entry, "same_path": METHODS[name].same_path, "through_knots": through_knots}
    ok = {n: e["duration"] for n, e in methods.items() if e["status"] == "ok"}
    along_path = {n: d for n, d in ok.items() if methods[n]["same_path"]}
    baseline = None
    if baseline_entry["status"] == "ok":
        baseline = {k: baseline_entry[k] for k in ("duration", "factor", "binding")}
    return {
        "method": request.method,
        "dof": trajectory.dof,
        "start_time": trajectory.start_time,
        "planned_duration": trajectory.duration,
        "baseline": baseline,
        "methods": methods,
        "fastest": min(ok, key=ok.get) if ok else None,
        "fastest_same_path": min(along_path, key=along_path.get) if along_path else None,
    }


def _samples(request, profile, start: float, duration: float) -> dict:
    """{time (T,), position, velocity, acceleration (T, dof)} of a method's profile over [start, start + duration]."""
    times = sample_times(request, start, start + duration)
    return {"time": times, **{name: np.asarray(profile(times, order)) for order, name in enumerate(DERIVATIVE_NAMES[:3])}}
