"""Task-space planning: a path for the robot's tip, timed by s(t), mapped to the joints (``planner.task_plan``).

    >>> from planner.task import task_plan
    >>> plan = task_plan({"robot": "rpr-planar", "task_space": "planar",
    ...                   "path": {"type": "line", "start": [5.2, 1.5, -1.6907], "goal": [2.2, -2.5, -0.1199]},
    ...                   "timing": {"duration": 2, "start_speed": {"path": 0.5}}})
    >>> plan.joints.position[50]            # q at t = 1 s (seed 002 Ex. 3 e)
    >>> plan.response()                     # the JSON of POST /v1/task-plan

A TaskPlan composes three immutable parts: its ``setup`` (TaskSetup: the robot, the path, the timing law, the
limits, the MappingSetting), the ``mapped`` result of its mapping (``planner.task.mapping``: pointwise, IK at every
sample; joint_spline, IK at the knots and a joint-space family through them) and its ``report``
(``planner.task.report``: task error, singularities, peaks, the limit check and the time scaling).

Limits: the robot's joint limits (velocity, acceleration, jerk, position), each replaced by the body's ``limits``
when given (``planner.schema.robot_limits``); ``task_limits`` bound |v|, |omega| and their accelerations.
``time_scaling: "apply"`` replans a pointwise plan with the scaled law (``TaskPlan.time_scaled``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import TypeAdapter

from ..caps import CAPS
from ..errors import InvalidProblem
from ..limits import POSITION, QUANTITIES
from ..robots import TASKS, Robot, inverse_kinematics, robot_from_spec
from ..sampling import sample_times
from ..schema import robot_limits
from ..validation import validate
from .kinematics import robot_task, targets_of
from .mapping import MAPPINGS, MappingSetting, follow_path
from .paths import LinePath, PoseValue, WaypointsPath
from .report import TaskReport, scaling_factor, task_report
from .response import task_plan_json
from .schema import LinePathModel, TaskPlanRequest
from .timing import TimedPath, timing_law

__all__ = [
    "TaskPlan",
    "build_path",
    "follow_path",
    "parse_task_plan",
    "path_space",
    "scaling_factor",
    "solve_task_plan",
    "task_plan",
    "task_plan_response",
]

_ADAPTER = TypeAdapter(TaskPlanRequest)
MAX_TASK_IK_SAMPLES = CAPS.max_task_samples
"""Sample instants of one task plan, each an IK solve (PLANNER_MAX_TASK_SAMPLES)."""
START_RESTARTS = 32
"""Random starts tried for the first pose when the request gives no initial_configuration."""
TASK_COORDINATES = {"planar": "(x, y, phi)", "planar_position": "(x, y)", "position": "(x, y, z)", "pose": "a 6-D pose (position and orientation)"}


def parse_task_plan(body) -> TaskPlanRequest:
    """Validate a task-plan body (a dict, or an already validated request); raises InvalidProblem naming each broken field."""
    if isinstance(body, TaskPlanRequest):
        return body
    return validate(_ADAPTER, body)


def path_space(request: TaskPlanRequest) -> str:
    """The space of the request's path: planar_position is the position space of a planar robot (its tip's (x, y),
    z its plane's)."""
    return "position" if request.task_space == "planar_position" else request.task_space


def path_poses(request: TaskPlanRequest, robot: Robot | None = None) -> list[PoseValue]:
    """The request's poses; planar_position: the plane's z filled in where only (x, y) was given (the robot must be planar)."""
    poses = request.poses
    if request.task_space != "planar_position":
        return poses
    if robot is None or not robot.planar:
        name = robot.name if robot is not None else "the robot"
        raise InvalidProblem(
            f"task_space 'planar_position' is the (x, y) of a robot that moves in its base xy plane; {name} does not: use 'position' (x, y, z)",
            loc=("task_space",),
        )
    plane = float(robot.forward(np.clip(np.zeros(robot.dof), robot.position_limits[:, 0], robot.position_limits[:, 1]))[2, 3])
    return [PoseValue(np.where(np.isnan(pose.position), plane, pose.position)) for pose in poses]


def build_path(request: TaskPlanRequest, robot: Robot | None = None):
    """The request's path as a LinePath or a WaypointsPath (robot: for task_space planar_position, its plane)."""
    poses = path_poses(request, robot)
    space = path_space(request)
    if isinstance(request.path, LinePathModel):
        return LinePath(space, poses[0], poses[1])
    return WaypointsPath(space, np.array(request.path.times, dtype=float), poses)


def check_task_rows(robot: Robot, task: str, space: str) -> None:
    """A robot with fewer joints than the task has coordinates cannot follow a path of it (in general): a 422 saying so,
    with the space it can follow."""
    rows = len(TASKS[task])
    if robot.dof >= rows:
        return
    joints = f"{robot.dof} joint{'s' if robot.dof != 1 else ''}"
    if task == "planar":
        hint = "; use task_space 'planar_position' (the tip's x, y)" if robot.dof >= 2 and robot.planar else ""
    elif task == "pose":
        hint = "; use task_space 'position' (x, y, z)" if robot.dof >= 3 else ""
    else:
        hint = ""
    raise InvalidProblem(
        f"task_space '{space}' asks the tip to follow {rows} coordinates, {TASK_COORDINATES[task]}, but {robot.name} has {joints}: "
        f"{joints} cannot follow {TASK_COORDINATES[task]} in general{hint}",
        loc=("task_space",),
    )


def joint_limits(robot: Robot, request: TaskPlanRequest) -> tuple[dict[str, np.ndarray], np.ndarray | None, dict[str, str]]:
    """({quantity: (dof,) limit} (finite limits only: joints without one get inf), position bounds (2, dof) or None,
    {quantity: "robot" | "body"}): the body's, and the robot's for each quantity the body leaves out (``robot_limits``)."""
    dof = robot.dof
    given = request.limits
    limits = {}
    for quantity in QUANTITIES:
        value = getattr(given, quantity) if given is not None else None
        if value is not None:
            array = np.broadcast_to(np.asarray(value, dtype=float), (dof,)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
            if array.shape != (dof,):
                raise InvalidProblem(
                    f"limits.{quantity} has {array.size} values but {robot.name} has {dof} joints; give one per joint or one for all",
                    loc=("limits", quantity),
                )
            limits[quantity] = array.copy()
    bounds = None
    if given is not None and given.position is not None:
        try:
            bounds = given.position_bounds(dof)
        except Exception as error:  # pydantic's custom error, raised outside validation
            raise InvalidProblem(f"limits.position: {error}", loc=("limits", "position")) from None
    limits, bounds, sources = robot_limits(robot, dof, limits, bounds)
    return limits, bounds, {q: sources[q] for q in (*QUANTITIES, POSITION) if q in sources}


def check_configuration(request: TaskPlanRequest, robot: Robot, space: str) -> None:
    """initial_configuration has one value per joint; a planar path needs a planar robot."""
    if request.initial_configuration is not None and len(request.initial_configuration) != robot.dof:
        raise InvalidProblem(
            f"initial_configuration has {len(request.initial_configuration)} values but {robot.name} has {robot.dof} joints",
            loc=("initial_configuration",),
        )
    if space == "planar" and not robot.planar:
        raise InvalidProblem(
            f"task_space 'planar' needs a robot that moves in its base xy plane; {robot.name} does not: use 'position' or 'pose'",
            loc=("task_space",),
        )


def check_plane(robot: Robot, poses: list[PoseValue], start: np.ndarray) -> None:
    """A planar robot's tip stays in the plane z = c of its base (c: its z at start (dof,)): every pose's z is c."""
    plane = float(robot.forward(start)[2, 3])
    for i, pose in enumerate(poses):
        if abs(pose.position[2] - plane) > 1e-9 * max(1.0, abs(plane)):
            raise InvalidProblem(
                f"pose {i} of the path has z = {float(pose.position[2])!r} but {robot.name} is planar: its tip moves in the plane "
                f"z = {plane:.12g} of its base; give z = {plane:.12g}",
                loc=("path",),
            )


def task_sample_times(request: TaskPlanRequest, law) -> np.ndarray:
    """(K,) the request's sample instants over the law's span [s], at most MAX_TASK_IK_SAMPLES (each an IK solve)."""
    times = sample_times(request, law.start_time, law.end_time)
    if times.size > MAX_TASK_IK_SAMPLES:
        raise InvalidProblem(
            f"the task plan has {times.size} sample instants, above the cap {MAX_TASK_IK_SAMPLES} (PLANNER_MAX_TASK_SAMPLES): "
            "each is an inverse kinematics solve; give fewer samples or a longer sample_period",
            loc=("samples",) if request.sample_period is None else ("sample_period",),
        )
    return times


def initial_configuration(request: TaskPlanRequest, robot: Robot, task: str, motion: TimedPath) -> np.ndarray:
    """(dof,) the request's; else one that reaches the path's first pose, found from the middle of the position
    ranges (0 clipped into a range open on a side) and, failing that, from START_RESTARTS random configurations
    (a fixed seed, so the answer is repeatable); else that middle."""
    if request.initial_configuration is not None:
        return np.array(request.initial_configuration, dtype=float)
    lower, upper = robot.position_limits[:, 0], robot.position_limits[:, 1]
    bounded = np.isfinite(lower) & np.isfinite(upper)
    middle = np.clip(0.0, lower, upper)
    middle[bounded] = (lower[bounded] + upper[bounded]) / 2
    first = targets_of(motion.at(np.array([motion.law.start_time])), task)[0]
    options = request.ik
    found = inverse_kinematics(
        robot, first, task, middle, tolerance=options.tolerance, max_iterations=options.max_iterations, restarts=START_RESTARTS
    )
    return found.q if found.converged else middle


@dataclass(frozen=True)
class TaskSetup:
    """What a task plan is asked: request; robot (with the body's position bounds); space (the path's) and task (the
    robot's); poses and path; law_description (timing_law's, or None for a law given); limits {quantity: (dof,)},
    position_bounds (2, dof) or None, limit_sources; task_limits {quantity: value}; setting (the mapping's input)."""

    request: TaskPlanRequest
    robot: Robot
    space: str
    task: str
    poses: list[PoseValue]
    path: object
    law_description: dict | None
    limits: dict[str, np.ndarray]
    position_bounds: np.ndarray | None
    limit_sources: dict[str, str]
    task_limits: dict[str, float]
    setting: MappingSetting


def task_setup(request: TaskPlanRequest, robot: Robot, law=None, law_description: dict | None = None) -> TaskSetup:
    """Check a request against its robot and build what the mapping needs. law: a timing law to use instead of the
    request's timing (a scaled one; law_description then describes it, or None)."""
    space = path_space(request)
    task = robot_task(robot, space)
    check_task_rows(robot, task, request.task_space)
    poses = path_poses(request, robot)
    path = build_path(request, robot)
    if law is None:
        law, law_description = timing_law(request.timing, path)
    motion = TimedPath(path, law)
    limits, position_bounds, limit_sources = joint_limits(robot, request)
    if limit_sources.get(POSITION) == "body":  # the IK honours the body's bounds: a copy of the robot with them
        robot = robot.with_position_limits(position_bounds[0], position_bounds[1])
    task_limits = request.task_limits.given() if request.task_limits is not None else {}
    check_configuration(request, robot, space)
    start = None
    if task == "planar_position":
        start = initial_configuration(request, robot, task, motion)
        check_plane(robot, poses, start)
    times = task_sample_times(request, law)
    if start is None:
        start = initial_configuration(request, robot, task, motion)
    mode = request.time_scaling or ("report" if limits or task_limits else "none")
    setting = MappingSetting(request, robot, task, motion, times, start, limits, position_bounds, mode)
    return TaskSetup(request, robot, space, task, poses, path, law_description, limits, position_bounds, limit_sources, task_limits, setting)


def _part(part: str, name: str, doc: str) -> property:
    """A read-only attribute of the plan that is ``name`` of its ``part`` (setup, mapped or report)."""
    return property(lambda plan: getattr(getattr(plan, part), name), doc=doc)


class TaskPlan:
    """A task plan: ``setup`` (TaskSetup), ``mapped`` (the mapping's result), ``report`` (TaskReport), each immutable.

    The attributes below read them: request, robot, space, task, path, law_description, limits / position_bounds /
    limit_sources, task_limits (setup); times (K,), target (TaskSamples, timed), joints (JointSamples), sigma (K,)
    sigma_min(J), ik (planner.robots.IKPath), ik_times, ik_notes, knot_times, joint_plan (joint_spline: the
    planner.Plan; else None), law (s(t), a PiecewisePolynomial) (mapped); achieved (TaskSamples by FK), position_error,
    orientation_error, singularity, peaks {quantity: (values (dof,), times (dof,))}, task_peaks, limits_check,
    time_scaling (report)."""

    def __init__(self, request: TaskPlanRequest, robot: Robot, law=None, *, law_description: dict | None = None, applied_scaling: dict | None = None):
        self.setup = task_setup(request, robot, law, law_description)
        self.mapped = MAPPINGS[request.mapping].map(self.setup.setting)
        setup = self.setup
        self.report: TaskReport = task_report(self.mapped, setup.space, setup.task_limits, setup.law_description, applied_scaling)

    request = _part("setup", "request", "The validated request.")
    robot = _part("setup", "robot", "The robot (with the body's position bounds).")
    space = _part("setup", "space", "The path's space: planar, position or pose.")
    task = _part("setup", "task", "The robot's task (planar, planar_position, position, pose).")
    poses = _part("setup", "poses", "The path's poses.")
    path = _part("setup", "path", "The LinePath or WaypointsPath.")
    law_description = _part("setup", "law_description", "The timing law's description, or None.")
    limits = _part("setup", "limits", "{quantity: (dof,)} joint limits.")
    position_bounds = _part("setup", "position_bounds", "(2, dof) position bounds, or None.")
    limit_sources = _part("setup", "limit_sources", '{quantity: "robot" | "body"}.')
    task_limits = _part("setup", "task_limits", "{quantity: value} task limits.")
    times = _part("mapped", "times", "(K,) sample instants [s].")
    target = _part("mapped", "target", "The timed task motion at the samples (TaskSamples).")
    joints = _part("mapped", "joints", "The joint samples (JointSamples).")
    sigma = _part("mapped", "sigma", "(K,) sigma_min(J) at the samples.")
    ik = _part("mapped", "ik", "The IK solves (planner.robots.IKPath).")
    ik_times = _part("mapped", "ik_times", "The IK solves' instants [s].")
    ik_notes = _part("mapped", "ik_notes", "Notes on the IK path (jumps, unreachable stretches).")
    knot_times = _part("mapped", "knot_times", "The IK instants the joint motion meets (pointwise: the samples).")
    joint_plan = _part("mapped", "joint_plan", "joint_spline: the planner.Plan through the knots; pointwise: None.")
    achieved = _part("report", "achieved", "The task motion by forward kinematics (TaskSamples).")
    position_error = _part("report", "position_error", "(K,) [m] achieved against target.")
    orientation_error = _part("report", "orientation_error", "(K,) [rad] achieved against target.")
    singularity = _part("report", "singularity", "The singularity report (planner.task.forward.singularity_report).")
    peaks = _part("report", "peaks", "{quantity: (values (dof,), times (dof,))}.")
    task_peaks = _part("report", "task_peaks", "{quantity: (value, time)} of the task motion.")
    limits_check = _part("report", "limits_check", "The limit check (JSON dict), or None.")
    time_scaling = _part("report", "time_scaling", "The time scaling (JSON dict), or None.")

    @property
    def mapping(self) -> str:
        return self.request.mapping

    @property
    def law(self):
        """s(t) (a PiecewisePolynomial); joint_spline: scaled as the joint plan's when that applied its time scaling."""
        return self.mapped.motion.law

    @property
    def start_time(self) -> float:
        return float(self.times[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def target_at(self, times: np.ndarray):
        """The timed task motion (TaskSamples) at instants (K,) [s]."""
        return self.mapped.motion.at(times)

    def scaling_factor(self) -> tuple[float, dict | None]:
        """(k, binding): the minimal uniform factor of the timing law to the joint and task limits, and what sets it."""
        return scaling_factor(self.limits, self.peaks, self.task_limits, self.task_peaks)

    def task_error(self) -> dict:
        """Worst task error by forward kinematics: over the IK solves (pointwise: every sample; joint_spline: the
        knots) and, for joint_spline, the deviation from the task path over the samples."""
        return self.mapped.task_error(self.position_error, self.orientation_error)

    def time_scaled(self, factor: float) -> TaskPlan:
        """A new plan with the timing law scaled by factor (t' = t0 + factor (t - t0)): its timing description's
        duration and boundary rates follow, and its time_scaling is this plan's, applied."""
        law = self.law.scale_time(factor)
        description = self.law_description
        scaled = {
            **description,
            "duration": law.duration,
            "start_rate": description["start_rate"] / factor,
            "end_rate": description["end_rate"] / factor,
        }
        return TaskPlan(self.request, self.robot, law, law_description=scaled, applied_scaling={**self.time_scaling, "applied": True})

    def response(self) -> dict:
        """The JSON of POST /v1/task-plan (plain JSON types)."""
        return task_plan_json(self)


def solve_task_plan(request: TaskPlanRequest) -> TaskPlan:
    """Plan a validated request; with ``time_scaling: "apply"`` a pointwise plan with a binding limit is replanned
    with the scaled law (the joint spline's joint plan applies its own)."""
    plan = TaskPlan(request, robot_from_spec(request.robot))
    scaling = plan.time_scaling
    if request.time_scaling == "apply" and plan.mapped.rescalable and scaling is not None and scaling["binding"] is not None:
        return plan.time_scaled(scaling["factor"])
    return plan


def task_plan(body) -> TaskPlan:
    """Validate a task-plan body and plan it (``planner.task_plan``). Raises InvalidProblem, Unreachable (an IK target
    out of reach: its time, pose and residual)."""
    return solve_task_plan(parse_task_plan(body))


def task_plan_response(body) -> dict:
    """The JSON of POST /v1/task-plan for a body."""
    return task_plan(body).response()
