"""``plan(body) -> dict``: contract v1 of POST /v1/plan, as a library call.

parse (pydantic, typed errors) -> family solve (coefficient-space QP) -> exact analysis -> response.
``solve_problem`` returns numpy arrays inside the dict (the service serializes them with orjson);
``plan`` returns plain JSON types. Both carry the same numbers.
"""
from __future__ import annotations

import contextlib
import gc
import math

import numpy as np
from pydantic import TypeAdapter, ValidationError

from . import analysis
from .caps import CAPS
from .errors import InvalidProblem, SolverFailure
from .families import SOLVERS
from .schema import PlanProblem
from .trajectory import PiecewisePolynomial

DEFAULT_SAMPLES = 101
_ADAPTER = TypeAdapter(PlanProblem)


def validation_errors(error: ValidationError) -> list[dict]:
    """pydantic errors as [{"loc", "msg", "type"}], the shape of FastAPI's 422 ``detail``."""
    return [{"loc": tuple(e["loc"]), "msg": e["msg"], "type": e["type"]} for e in error.errors(include_url=False)]


def validate(adapter: TypeAdapter, body):
    """``adapter.validate_python(body)``, with pydantic's errors raised as InvalidProblem."""
    try:
        return adapter.validate_python(body)
    except ValidationError as error:
        errors = validation_errors(error)
        summary = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'body'}: {e['msg']}" for e in errors[:5])
        raise InvalidProblem(summary, errors=errors) from None


def parse_problem(body: dict):
    """Validate a plan body; raises InvalidProblem naming every broken field and rule."""
    return validate(_ADAPTER, body)


def plan(body: dict) -> dict:
    """Solve a plan body (contract v1) and return the response as plain JSON types."""
    response = solve_problem(parse_problem(body))
    with paused_gc():
        return to_json_types(response)


@contextlib.contextmanager
def paused_gc():
    """Pause the cyclic garbage collector while building large lists of lists (no cycles are made);
    for a 10k-knot response its repeated young-generation passes cost more than the building itself."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def sample_times(problem, start: float, end: float) -> np.ndarray:
    """Sample instants over [start, end]: `samples` evenly spaced (default 101), or every `sample_period`."""
    if problem.sample_period is None:
        return np.linspace(start, end, problem.samples or DEFAULT_SAMPLES)
    period = problem.sample_period
    steps = (end - start) / period * (1 + 1e-12)  # may be inf for a denormal period
    if not steps < min(CAPS.max_samples, CAPS.max_sample_values // problem.dof):
        count = f"{math.floor(steps) + 2}" if math.isfinite(steps) else "unboundedly many"
        raise InvalidProblem(
            f"sample_period {period!r} over the duration {end - start!r} gives {count} samples x {problem.dof} joints, "
            f"above the caps ({CAPS.max_samples} samples, {CAPS.max_sample_values} values)",
            loc=("sample_period",),
        )
    count = math.floor(steps) + 1
    times = start + period * np.arange(count)
    if end - times[-1] > 1e-9 * period:
        times = np.append(times, end)
    else:
        times[-1] = end
    return times


def solve_problem(problem) -> dict:
    """Solve a validated problem; the response dict holds numpy arrays for the large fields.

    Floating-point overflow in extreme units is not warned about: the result is checked for finiteness
    and a non-finite one raises SolverFailure.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _solve_problem(problem)


def _solve_problem(problem) -> dict:
    trajectory, solver = SOLVERS[problem.method](problem)
    peak = analysis.peaks(trajectory)
    limits = problem.limit_arrays
    scaling = None
    mode = problem.scaling_mode
    if mode != "none" and limits:
        factor, binding = analysis.scaling_factor(peak, limits)
        notes = analysis.boundary_notes(trajectory)
        if binding is None:  # no motion at all: nothing to scale
            factor = 1.0
            notes.append("the motion is stationary: scaling is undefined, the duration is kept")
        scaled = trajectory.scale_time(factor)
        if not np.all(np.isfinite(scaled.breaks)):
            raise InvalidProblem(f"time scaling by {factor:g} overflows the times; check the limits' units", loc=("limits",))
        scaling = {
            "factor": factor,
            "duration": scaled.duration,
            "binding": None
            if binding is None
            else {
                "joint": binding[0],
                "quantity": binding[1],
                "time": binding[2],
                "scaled_time": float(trajectory.start_time + factor * (binding[2] - trajectory.start_time)),
            },
            "applied": mode == "apply",
            "notes": notes,
        }
        if mode == "apply":
            trajectory = scaled
            peak = analysis.peaks(trajectory)
    with paused_gc():
        response = describe(trajectory, problem, peak)
    check_finite(response)
    if problem.profile_format == "ros":
        response["samples"] = ros_points(response["samples"], trajectory.start_time, problem.joint_names or [f"joint_{j}" for j in range(trajectory.dof)])
    response["limits_check"] = analysis.limits_check(peak, limits)
    response["time_scaling"] = scaling
    response["solver"] = solver
    return response


def describe(trajectory: PiecewisePolynomial, problem, peak: dict) -> dict:
    """Coefficients, knots, peaks and samples of a trajectory in the problem's basis."""
    coefficients = trajectory.coefficients_in(problem.basis)
    breaks = trajectory.breaks
    bounds = breaks.tolist()
    degrees = trajectory.degrees.tolist()
    if min(degrees) == coefficients.shape[2] - 1:
        per_segment = list(coefficients)  # views, one per segment
    else:  # mixed degrees (4-3-4): trim the zero padding
        per_segment = [coefficients[i, :, : d + 1] for i, d in enumerate(degrees)]
    segments = [
        {"start_time": bounds[i], "end_time": bounds[i + 1], "degree": d, "coefficients": c}
        for i, (d, c) in enumerate(zip(degrees, per_segment))
    ]
    times = sample_times(problem, trajectory.start_time, trajectory.end_time)
    sampled = trajectory.evaluate_orders(times, 4)
    knots = trajectory.knot_states(3)
    return {
        "_coefficients_finite": bool(np.isfinite(coefficients).all()),
        "method": problem.method,
        "dof": trajectory.dof,
        "duration": trajectory.duration,
        "breaks": breaks,
        "basis": problem.basis,
        "segments": segments,
        "knots": {"time": breaks, "position": knots[0], "velocity": knots[1], "acceleration": knots[2]},
        "peaks": {
            q: [{"joint": j, "value": v, "time": t} for j, (v, t) in enumerate(zip(value.tolist(), at.tolist()))]
            for q, (value, at) in peak.items()
        },
        "samples": {"time": times, "position": sampled[0], "velocity": sampled[1], "acceleration": sampled[2], "jerk": sampled[3]},
    }


def ros_points(samples: dict, start: float, joint_names: list[str]) -> dict:
    """Samples as trajectory_msgs/JointTrajectory: joint_names and points with time_from_start {sec, nanosec}."""
    offset = samples["time"] - start
    nanoseconds = np.rint(offset * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(nanoseconds, 1_000_000_000)
    position, velocity, acceleration = samples["position"].tolist(), samples["velocity"].tolist(), samples["acceleration"].tolist()
    return {
        "joint_names": list(joint_names),
        "points": [
            {
                "positions": position[i],
                "velocities": velocity[i],
                "accelerations": acceleration[i],
                "time_from_start": {"sec": int(sec[i]), "nanosec": int(nanosec[i])},
            }
            for i in range(offset.size)
        ],
    }


def check_finite(response: dict) -> None:
    """Raise SolverFailure if any number in the response is NaN or infinite (overflow in the user's units)."""
    arrays = [response["breaks"], *response["knots"].values(), *response["samples"].values()]
    total = sum(float(a.sum()) for a in arrays) + sum(p["value"] + p["time"] for v in response["peaks"].values() for p in v)
    if math.isfinite(total) and response.pop("_coefficients_finite"):
        return  # a finite sum means every term is finite; an infinite one is checked term by term below
    response.pop("_coefficients_finite", None)
    ok = all(np.isfinite(a).all() for a in arrays) and all(
        math.isfinite(p["value"]) and math.isfinite(p["time"]) for v in response["peaks"].values() for p in v
    )
    if not ok or not np.isfinite(np.concatenate([s["coefficients"].ravel() for s in response["segments"]])).all():
        raise SolverFailure("the result overflows floating point (non-finite numbers); rescale the units of times or positions")


def to_json_types(response: dict) -> dict:
    """The response with its numpy arrays as lists (they sit at the top level, one level down, and in the
    segments' coefficients); everything else is plain already."""

    def plain(value):
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, dict):
            return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in value.items()}
        return value

    out = {k: plain(v) for k, v in response.items()}
    out["segments"] = [{**s, "coefficients": s["coefficients"].tolist()} for s in response["segments"]]
    return out
