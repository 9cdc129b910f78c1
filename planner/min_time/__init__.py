"""Minimum time, compared: uniform scaling vs TOPP-RA vs Ruckig vs optimized segment durations.

    >>> from planner.min_time import min_time
    >>> min_time({"method": "cubic_spline", "times": [1, 2, 2.5, 4], "positions": [45, 90, -45, 45],
    ...           "limits": {"velocity": 250, "acceleration": 1000}})["methods"]["toppra"]["duration"]

The body is a plan body with ``limits`` plus optional ``methods``, per-method options and
``include_samples`` (planner.min_time.schema). Response (plain JSON types from ``min_time``)::

    {"method", "dof", "start_time", "planned_duration",
     "baseline": {"duration", "factor", "binding"} | null,          # uniform scaling, always computed
     "methods": {name: {"status": "ok"|"failed"|"not_applicable", "duration" (ok only), "solve_time_s",
                        "message" (not ok), "ratio_to_uniform" (ok), "max_limit_ratio", ...,
                        "samples": {"time", "position", "velocity", "acceleration"} (include_samples)}},
     "fastest": name | null}

A method that fails (typed planner errors, toppra's None, RuckigError / ValueError, any other exception
of a peer library) is reported ``failed`` with its reason; the others still answer. Number fields are
never NaN or null: a method whose numbers are not finite is reported failed and has no ``duration``.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .. import analysis
from ..errors import PlannerError
from ..families import SOLVERS
from ..plan import sample_times
from . import optimized_durations, ruckig_method, toppra_method, uniform
from .schema import METHODS, MinTimeRequest, parse_min_time

__all__ = ["min_time", "solve_min_time", "parse_min_time", "MinTimeRequest", "METHODS"]


def min_time(body: dict) -> dict:
    """Validate a min-time body and compare the methods; plain JSON types. Raises InvalidProblem on a bad body."""
    return to_json_types(solve_min_time(parse_min_time(body)))


def to_json_types(value):
    """numpy arrays and scalars to lists and floats, recursively (the response nests three levels deep)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: to_json_types(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json_types(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _guarded(run, *args):
    """(entry, profile, solve_time_s) of one method; its failures become a failed entry."""
    started = time.perf_counter()
    try:
        entry, profile = run(*args)
    except PlannerError as error:
        entry, profile = {"status": "failed", "message": error.message}, None
    except Exception as error:  # peers: RuckigError, ValueError (-101), toppra internals, numerical errors
        entry, profile = {"status": "failed", "message": f"{type(error).__name__}: {str(error).strip() or 'no message'}"}, None
    return entry, profile, time.perf_counter() - started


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


def solve_min_time(request) -> dict:
    """Compare the requested methods on a validated request; the response holds numpy arrays."""
    trajectory, _ = SOLVERS[request.method](request)
    analysis.require_finite(trajectory)
    base_entry, scaled, base_time = _guarded(uniform.run, request, trajectory)
    runners = {
        "uniform_scaling": lambda: (base_entry, scaled, base_time),
        "toppra": lambda: _guarded(toppra_method.run, request, trajectory),
        "ruckig": lambda: _guarded(ruckig_method.run, request, trajectory, scaled),
        "optimized_durations": lambda: _guarded(optimized_durations.run, request, trajectory, scaled),
    }
    uniform_duration = base_entry.get("duration") if base_entry["status"] == "ok" else None
    methods = {}
    for name in request.method_list:
        entry, profile, seconds = runners[name]()
        entry = {**entry, "solve_time_s": seconds}
        if entry["status"] == "ok":
            if uniform_duration:
                entry["ratio_to_uniform"] = entry["duration"] / uniform_duration
            if request.include_samples and profile is not None:
                entry["samples"] = _samples(request, profile, trajectory.start_time, entry["duration"])
        if not _finite(entry):
            entry = {"status": "failed", "message": "the method returned non-finite numbers", "solve_time_s": seconds}
        if entry["status"] != "ok":
            entry.pop("duration", None)
        methods[name] = entry
    ok = {n: e["duration"] for n, e in methods.items() if e["status"] == "ok"}
    baseline = None
    if base_entry["status"] == "ok":
        baseline = {k: base_entry[k] for k in ("duration", "factor", "binding")}
    return {
        "method": request.method,
        "dof": trajectory.dof,
        "start_time": trajectory.start_time,
        "planned_duration": trajectory.duration,
        "baseline": baseline,
        "methods": methods,
        "fastest": min(ok, key=ok.get) if ok else None,
    }


def _samples(request, profile, start: float, duration: float) -> dict:
    """{time (T,), position, velocity, acceleration (T, dof)} of a method's profile over [start, start + duration]."""
    times = sample_times(request, start, start + duration)
    return {"time": times, **{name: np.asarray(profile(times, order)) for order, name in enumerate(("position", "velocity", "acceleration"))}}
