"""Minimum time along a task path: POST /v1/min-time with a task-plan body (``"method": "task_plan"``).

    >>> from planner.task.min_time import task_min_time
    >>> task_min_time({"method": "task_plan", "robot": "panda", "task_space": "pose", "path": {...}, "timing": {"duration": 2}})

The same response shape as the joint min-time (``planner.min_time``): {method, dof, start_time, planned_duration,
baseline, methods: {name: {status, duration, ...}}, fastest, fastest_same_path}, plus ``robot``.

- ``uniform_scaling``: the minimal uniform factor of the timing law to the joint limits (and ``task_limits``), from
  the pointwise mapping at ``check_samples`` instants; the scaled motion is checked at the same instants (a peak
  between them is not seen: ``verification`` says so).
- ``toppra``: the joint path q(s), s in [0, 1], a clamped cubic spline through inverse kinematics at ``path_samples``
  values of s (end slopes q_s = J^+ r_s), retimed by TOPP-RA under the joint velocity and acceleration limits and
  checked exactly on that spline, as ``planner.min_time.toppra_method`` does (certified by uniform scaling where it
  exceeds a limit between grid points). ``path_error`` is how far the spline's tip leaves the task path, by
  forward kinematics at the midpoints between the IK samples. It starts and ends at rest. A jerk limit or task
  limits are not TOPP-RA constraints here: then it is not_applicable (``duration_ignoring_jerk`` for jerk).
- the methods that neither are the baseline nor time a path given as geometry (``MinTimeMethod.along_path``; ``ruckig``
  and ``optimized_durations`` today): not_applicable, as they leave the task path.

The methods, their order and their flags come from the registry (``planner.min_time.methods.METHODS``).
"""

from __future__ import annotations

import time
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, Strict, TypeAdapter, model_validator

from ..caps import CAPS
from ..contract import to_json_types
from ..errors import InvalidProblem, PlannerError
from ..families.cubic_spline import FAMILY as CUBIC_SPLINE
from ..limits import LIMIT_TOLERANCE
from ..min_time import min_time as joint_min_time
from ..min_time.method import MinTimeMethod
from ..min_time.methods import BASELINE, METHODS
from ..robots import robot_from_spec
from ..types import StrictInt, rule_error
from ..validation import validate
from .kinematics import achieved_task, joint_derivatives, robot_task, targets_of
from .plan import TaskPlan, build_path, follow_path, path_space
from .schema import TaskPlanRequest


def keeps_task_path(name: str) -> bool:
    """Whether a registered method keeps the tip on the task path: the baseline (the timing law scaled) and the methods
    that time a path given as geometry (``MinTimeMethod.along_path``)."""
    return name == BASELINE or METHODS[name].along_path is not None


def leaves_path_message(name: str) -> str:
    keeping = ", ".join(n for n in METHODS if keeps_task_path(n))
    return f"{name} is not applicable: it leaves the task path: a task-space minimum time keeps the tip on the path ({keeping})"


PATH_ERROR_NOTE_TOLERANCE = 1e-6
"""A joint spline path whose tip leaves the task path by more than this (m or rad) gets a note to raise path_samples."""


class TaskMinTimeRequest(TaskPlanRequest):
    """A task-plan body with the min-time options: minimum time along the same task path."""

    methods: Annotated[list[Literal[tuple(METHODS)]], Field(min_length=1, max_length=len(METHODS))] | None = Field(
        None, description="Methods to run (default all), answered in this order."
    )
    path_samples: StrictInt = Field(201, ge=4, le=CAPS.max_task_samples, description="toppra: IK samples in s of the joint path spline q(s).")
    gridpoints: StrictInt = Field(1000, ge=10, le=CAPS.max_toppra_gridpoints, description="toppra: path grid intervals.")
    check_samples: StrictInt = Field(1001, ge=3, le=CAPS.max_task_samples, description="uniform_scaling: instants of the pointwise check.")
    include_samples: Annotated[bool, Strict()] = Field(
        False, description="Accepted for the joint min-time's shape; task samples are not returned here."
    )

    @model_validator(mode="after")
    def _methods_once(self):
        if self.methods is not None and len(set(self.methods)) != len(self.methods):
            raise rule_error("methods", "methods lists a method twice; name each method once")
        return self

    @property
    def method_list(self) -> list[str]:
        return list(self.methods) if self.methods is not None else list(METHODS)


_ADAPTER = TypeAdapter(TaskMinTimeRequest)


def parse_task_min_time(body) -> TaskMinTimeRequest:
    if isinstance(body, TaskMinTimeRequest):
        return body
    return validate(_ADAPTER, body)


def _plan_request(request: TaskMinTimeRequest, samples: int) -> TaskPlanRequest:
    """The task-plan part of the request, pointwise at ``samples`` instants, without scaling."""
    fields = request.model_dump(exclude_unset=True)
    for name in set(TaskMinTimeRequest.model_fields) - set(TaskPlanRequest.model_fields) | {"joint_spline"}:
        fields.pop(name, None)
    fields.update(mapping="pointwise", samples=samples, time_scaling="none")
    fields.pop("sample_period", None)
    return TaskPlanRequest.model_validate(fields)


def _ratio(plan: TaskPlan) -> float:
    worst = 0.0
    for quantity, limit in plan.limits.items():
        value, _ = plan.peaks[quantity]
        finite = np.isfinite(limit)
        if finite.any():
            worst = max(worst, float(np.max(np.abs(value[finite]) / limit[finite])))
    for quantity, limit in plan.task_limits.items():
        worst = max(worst, plan.task_peaks[quantity][0] / limit)
    return worst


def _uniform(request: TaskMinTimeRequest, robot) -> tuple[dict, TaskPlan]:
    base = _plan_request(request, request.check_samples)
    plan = TaskPlan(base, robot)
    factor, binding = plan.scaling_factor()
    if binding is None:
        return {"status": "not_applicable", "message": "the planned motion is stationary: there is no minimum time to scale to"}, plan
    scaled = TaskPlan(base, robot, law=plan.law.scale_time(factor))
    ratio = _ratio(scaled)
    entry = {
        "factor": factor,
        "binding": {**binding, "scaled_time": plan.law.start_time + factor * (binding["time"] - plan.law.start_time)},
        "max_limit_ratio": ratio,
        "verification": f"dense: the scaled pointwise motion at {request.check_samples} instants (jerk by finite differences)",
    }
    if request.mapping == "joint_spline":
        entry["notes"] = ["along the task path itself (IK at every check instant), not the body's joint spline between the knots"]
    if ratio > 1 + LIMIT_TOLERANCE:
        return {"status": "failed", **entry, "message": f"the scaled motion is {ratio:.6g} x a limit at the check instants"}, plan
    return {"status": "ok", "duration": scaled.duration, **entry}, plan


def joint_path(request: TaskPlanRequest, robot, samples: int):
    """(q(s) as a PiecewisePolynomial over s in [0, 1] (a clamped cubic spline), s (N,), IK q (N, dof), the path object).

    Inverse kinematics at N values of s evenly spaced (warm-started from initial_configuration); end slopes
    q_s = J^+ r_s."""
    from ..plan import solve

    path = build_path(request, robot)
    s = np.linspace(0.0, 1.0, samples)
    geometry = path.evaluate(s)
    start = np.array(request.initial_configuration, dtype=float) if request.initial_configuration is not None else None
    if start is None:
        start = np.clip(np.zeros(robot.dof), robot.position_limits[:, 0], robot.position_limits[:, 1])
    task = robot_task(robot, path_space(request))
    ik = follow_path(robot, targets_of(geometry, task), task, start, s, request.ik)
    ends = np.array([0, -1])
    slopes, _, _ = joint_derivatives(robot, task, ik.q[ends], geometry.velocity[ends], geometry.acceleration[ends])
    body = {
        "method": CUBIC_SPLINE.name,
        "times": s.tolist(),
        "positions": ik.q.tolist(),
        "start_velocity": slopes[0].tolist(),
        "end_velocity": slopes[1].tolist(),
    }
    return solve(body, time_scaling="none").trajectory, s, ik, path


def path_error(trajectory, robot, space: str, path, s: np.ndarray) -> dict:
    """Worst distance of the spline's tip from the task path at the midpoints of s (position m, orientation rad)."""
    middle = 0.5 * (s[1:] + s[:-1])
    q = trajectory(middle, 0)
    zeros = np.zeros_like(q)
    target = path.evaluate(middle)
    achieved = achieved_task(robot, robot_task(robot, space), space, q, zeros, zeros, target)
    position, orientation = target.errors(achieved)
    return {"position": float(position.max()), "orientation": float(orientation.max()), "s": float(middle[int(np.argmax(position + orientation))])}


def _along_path(method: MinTimeMethod, request: TaskMinTimeRequest, robot, plan: TaskPlan) -> dict:
    """The entry of a method that times a path given as geometry (``MinTimeMethod.along_path``): the joint path
    spline q(s) through IK at ``path_samples`` values of s, timed by the method under the joint limits."""
    if plan.task_limits:
        return {"status": "not_applicable", "message": f"task_limits are not joint constraints of {method.name} here: use {BASELINE}"}
    limits = {q: np.where(np.isfinite(v), v, CAPS.max_abs_value) for q, v in plan.limits.items()}
    trajectory, s, ik, path = joint_path(request, robot, request.path_samples)
    fidelity = path_error(trajectory, robot, path_space(request), path, s)
    options = None
    if method.Options is not None:  # the task request's flat fields named like the method's options (toppra: gridpoints)
        options = method.Options.model_validate(
            {name: getattr(request, name) for name in method.Options.model_fields if name in type(request).model_fields}
        )
    entry = dict(method.along_path(trajectory, limits, options).entry)
    notes = list(entry.pop("notes", []))
    if max(fidelity["position"], fidelity["orientation"]) > PATH_ERROR_NOTE_TOLERANCE:
        notes.append(
            f"the joint path spline leaves the task path by up to {max(fidelity['position'], fidelity['orientation']):.3g} (m or rad): raise path_samples"
        )
    notes.append("retimed from rest to rest along the path (the timing law's boundary speeds are not kept)")
    entry.update(
        path_samples=request.path_samples,
        path_error=fidelity,
        ik_iterations=int(ik.iterations.sum()),
        verification="exact peaks of the retimed joint path spline",
        notes=notes,
    )
    return entry


def _guarded(function, *args) -> tuple[dict, float]:
    started = time.perf_counter()
    try:
        entry = function(*args)
    except PlannerError as error:
        entry = {"status": "failed", "message": error.message}
    except Exception as error:  # toppra internals, numerical errors
        entry = {"status": "failed", "message": f"{type(error).__name__}: {str(error).strip() or 'no message'}"}
    return entry, time.perf_counter() - started


def solve_task_min_time(request: TaskMinTimeRequest, time_budget_s: float | None = None) -> dict:
    """Compare the methods on a validated task min-time request (plain JSON types)."""
    robot = robot_from_spec(request.robot)
    started = time.perf_counter()
    uniform, plan = _uniform(request, robot)
    uniform_time = time.perf_counter() - started
    if not plan.limits and not plan.task_limits:
        raise InvalidProblem("a task min-time needs limits: the robot has none and the body gives none (limits or task_limits)", loc=("limits",))
    results = {BASELINE: (uniform, uniform_time)}
    for name in request.method_list:
        method = METHODS[name]
        if method.along_path is not None:
            results[name] = _guarded(_along_path, method, request, robot, plan)
        elif name != BASELINE:
            results[name] = ({"status": "not_applicable", "message": leaves_path_message(name)}, 0.0)
    uniform_duration = uniform.get("duration") if uniform["status"] == "ok" else None
    methods = {}
    for name in request.method_list:
        entry, seconds = results[name]
        same_path = METHODS[name].same_path
        entry = {**entry, "solve_time_s": seconds, "same_path": same_path, "through_knots": same_path}
        if entry["status"] == "ok" and uniform_duration:
            entry["ratio_to_uniform"] = entry["duration"] / uniform_duration
        methods[name] = entry
    ok = {n: e["duration"] for n, e in methods.items() if e["status"] == "ok"}
    baseline = None
    if uniform["status"] == "ok":
        baseline = {k: uniform[k] for k in ("duration", "factor")} | {"binding": uniform["binding"]}
    return to_json_types(
        {
            "method": "task_plan",
            "dof": robot.dof,
            "robot": robot.name,
            "start_time": plan.start_time,
            "planned_duration": plan.duration,
            "baseline": baseline,
            "methods": methods,
            "fastest": min(ok, key=ok.get) if ok else None,
            "fastest_same_path": min(ok, key=ok.get) if ok else None,
        }
    )


def task_min_time(body, time_budget_s: float | None = None) -> dict:
    """Validate a task min-time body and compare the methods."""
    return solve_task_min_time(parse_task_min_time(body), time_budget_s)


def min_time(body, time_budget_s: float | None = None) -> dict:
    """The minimum time of any min-time body, plain JSON types: a task-plan body (``"method": "task_plan"``) along its
    task path, any other as a joint plan's (``planner.min_time.min_time``). The answer of the min-time kind."""
    if isinstance(body, dict) and body.get("method") == "task_plan":
        return to_json_types(task_min_time(body, time_budget_s=time_budget_s))
    return joint_min_time(body, time_budget_s=time_budget_s)
