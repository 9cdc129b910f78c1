"""Task-space planning: a path for the robot's tip, timed by s(t), mapped to the joints (``planner.task_plan``).

    >>> from planner.task import task_plan
    >>> plan = task_plan({"robot": "rpr-planar", "task_space": "planar",
    ...                   "path": {"type": "line", "start": [5.2, 1.5, -1.6907], "goal": [2.2, -2.5, -0.1199]},
    ...                   "timing": {"duration": 2, "start_speed": {"path": 0.5}}})
    >>> plan.joints.position[50]            # q at t = 1 s (seed 002 Ex. 3 e)
    >>> plan.response()                     # the JSON of POST /v1/task-plan

Mappings:

- ``pointwise`` (seed 002): inverse kinematics at every sample instant (``planner.robots.inverse_kinematics_along``,
  warm-started, ``initial_configuration`` picking the branch, position limits honoured, a redundant robot's
  self-motion away from its limits); q' = J^+ r' + N v0 and q'' = J^+ (r'' - J' q') + N a0, v0 and a0 the IK
  path's own finite-difference rates (``planner.task.kinematics``). Jumps of the IK path: ``ik.branch_switches``. Peaks, the limit check and the uniform time scaling are
  taken over the samples (``peaks_from: "samples"``): jerk by differentiating the sampled q'' (second order).
- ``joint_spline`` (seed 004): inverse kinematics at the path's poses (or ``joint_spline.knots`` instants) only,
  then a joint-space family (``planner.solve``) through those configurations with the boundary joint velocities
  J^+ r'; the joint plan (coefficients, exact peaks and limit check) is the answer, and the task view of its
  samples (forward kinematics) says how far it leaves the task path between the knots.

Limits: the robot's joint limits (velocity, acceleration, jerk, position), each replaced by the body's ``limits``
when given; ``task_limits`` bound |v|, |omega| and their accelerations. Uniform time scaling of the timing law
(t' = t0 + k (t - t0)) divides the r-th joint and task derivatives by k^r and keeps the path, so k = max over
every limited quantity of (peak / limit)^(1/r); ``time_scaling: "apply"`` replans with the scaled law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import TypeAdapter

from ..caps import CAPS
from ..errors import InvalidProblem
from ..limits import LIMIT_TOLERANCE, QUANTITIES, QUANTITY_ORDER, position_within
from ..plan import validate
from ..robots import TASKS, Robot, inverse_kinematics_along, robot_from_spec
from ..sampling import sample_times
from .forward import singularity_report
from .kinematics import achieved_task, joint_derivatives, robot_task, targets_of
from .paths import LinePath, PoseValue, TaskSamples, WaypointsPath
from .schema import LinePathModel, TaskPlanRequest
from .timing import timing_law

_ADAPTER = TypeAdapter(TaskPlanRequest)
FOLLOW_SAMPLES = 201
"""The IK follows the task path through at least this many instants (joint_spline: to keep the knots on one branch;
pointwise with fewer samples: so that a jump between two of them is a branch switch, not a coarse sampling)."""
TASK_QUANTITIES = {"linear_velocity": 1, "angular_velocity": 1, "linear_acceleration": 2, "angular_acceleration": 2}
"""Task limits and their derivative orders."""
MAX_TASK_IK_SAMPLES = CAPS.max_task_samples
"""Sample instants of one task plan, each an IK solve (PLANNER_MAX_TASK_SAMPLES)."""


def parse_task_plan(body) -> TaskPlanRequest:
    """Validate a task-plan body (a dict, or an already validated request); raises InvalidProblem naming each broken field."""
    if isinstance(body, TaskPlanRequest):
        return body
    return validate(_ADAPTER, body)


@dataclass
class JointSamples:
    """times (K,) [s]; position, velocity, acceleration, jerk (K, dof) in the joints' units (rad or m per s^r)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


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
    plane = float(robot.forward(np.clip(np.zeros(robot.dof), robot._lower, robot._upper))[2, 3])
    return [PoseValue(np.where(np.isnan(pose.position), plane, pose.position)) for pose in poses]


def build_path(request: TaskPlanRequest, robot: Robot | None = None):
    """The request's path as a LinePath or a WaypointsPath (robot: for task_space planar_position, its plane)."""
    poses = path_poses(request, robot)
    space = path_space(request)
    if isinstance(request.path, LinePathModel):
        return LinePath(space, poses[0], poses[1])
    return WaypointsPath(space, np.array(request.path.times, dtype=float), poses)


TASK_COORDINATES = {"planar": "(x, y, phi)", "planar_position": "(x, y)", "position": "(x, y, z)", "pose": "a 6-D pose (position and orientation)"}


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
    {quantity: "robot" | "body"}): the robot's, each replaced by the body's when given."""
    dof = robot.dof
    limits, sources = {}, {}
    given = request.limits
    for quantity in QUANTITIES:
        value = getattr(given, quantity) if given is not None else None
        if value is not None:
            array = np.broadcast_to(np.asarray(value, dtype=float), (dof,)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
            if array.shape != (dof,):
                raise InvalidProblem(
                    f"limits.{quantity} has {array.size} values but {robot.name} has {dof} joints; give one per joint or one for all",
                    loc=("limits", quantity),
                )
            limits[quantity], sources[quantity] = array.copy(), "body"
        else:
            own = getattr(robot, f"{quantity}_limits")
            if own is not None and np.isfinite(own).any():
                limits[quantity], sources[quantity] = np.asarray(own, dtype=float), "robot"
    bounds = None
    if given is not None and given.position is not None:
        try:
            bounds = given.position_bounds(dof)
        except Exception as error:  # pydantic's custom error, raised outside validation
            raise InvalidProblem(f"limits.position: {error}", loc=("limits", "position")) from None
        sources["position"] = "body"
    elif np.isfinite(robot.position_limits).any():
        bounds = robot.position_limits.T.copy()
        sources["position"] = "robot"
    return limits, bounds, sources


MAX_BRANCH_REPAIRS = 8
"""Jumps re-solved from the previous sample without the closed form, at most this many per path."""


START_RESTARTS = 32
"""Random starts tried for the first pose when the request gives no initial_configuration."""


def follow_path(robot: Robot, targets: np.ndarray, task: str, start: np.ndarray, times: np.ndarray, options):
    """IK along targets (planner.robots.inverse_kinematics_along), warm-started from ``start``, every jump (a step above
    ``options.branch_jump``, or one the task motion does not explain) kept only if it is real: a closed form picks one
    of a continuum of solutions at a singular target (the RP robot at its base: any q1), so the samples from the one
    before a jump on are solved again by the numerical iteration alone; the jump stays (and is reported) when that
    does not remove it."""
    from ..errors import Unreachable
    from ..robots import IKPath

    def along(first: int, initial: np.ndarray, closed_form: bool):
        return inverse_kinematics_along(
            robot,
            targets[first:],
            task,
            initial,
            options.branch_jump,
            times=times[first:],
            tolerance=options.tolerance,
            max_iterations=options.max_iterations,
            closed_form=closed_form,
        )

    path = along(0, start, True)
    kept = []  # switches confirmed real
    for _ in range(MAX_BRANCH_REPAIRS):
        pending = [switch for switch in path.branch_switches if switch.index not in {k.index for k in kept}]
        if not pending:
            break
        i = pending[0].index
        try:  # from sample i - 1 (its own solution: no step), so that the step to sample i is tested as any other
            rest = along(i - 1, path.q[i - 1], False)
        except Unreachable:
            kept.append(pending[0])
            continue
        if any(switch.index == 1 for switch in rest.branch_switches):
            kept.append(pending[0])
            continue
        for switch in rest.branch_switches:
            switch.index += i - 1
        earlier = [switch for switch in path.branch_switches if switch.index < i]
        path = IKPath(
            q=np.concatenate([path.q[: i - 1], rest.q]),
            residuals=np.concatenate([path.residuals[: i - 1], rest.residuals]),
            iterations=np.concatenate([path.iterations[: i - 1], rest.iterations]),
            task_errors=np.concatenate([path.task_errors[: i - 1], rest.task_errors]),
            threshold=path.threshold,
            branch_switches=earlier + rest.branch_switches,
        )
    return path


def merged_times(grid: np.ndarray, required: np.ndarray) -> np.ndarray:
    """The sorted union of two sets of instants (s), with the grid's instants within 1e-9 of the span of a required one
    dropped: a rounding twin (0.94 and 0.9400000000000001) would make a 1e-16 s step, whose finite differences blow up."""
    required = np.unique(required)
    span = max(float(np.ptp(np.concatenate([grid, required]))), 1e-300)
    near = np.searchsorted(required, grid)
    gap = np.minimum(
        np.abs(grid - required[np.clip(near, 0, required.size - 1)]),
        np.abs(grid - required[np.clip(near - 1, 0, required.size - 1)]),
    )
    return np.union1d(grid[gap > 1e-9 * span], required)


def with_position_limits(robot: Robot, bounds: np.ndarray) -> Robot:
    """A shallow copy of robot (the same Pinocchio model and data) with position limits bounds (2, dof) [min; max]."""
    import copy

    bounded = copy.copy(robot)
    bounded.position_limits = bounds.T.copy()
    bounded._lower, bounded._upper = bounds[0].copy(), bounds[1].copy()
    return bounded


def _sampled_peak(values: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signed value at max |x| per column, its instant) of samples (K, n)."""
    index = np.argmax(np.abs(values), axis=0)
    columns = np.arange(values.shape[1])
    return values[index, columns], times[index]


def _jerk(times: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """d q''/dt by second-order finite differences of the samples (zeros for fewer than 3 samples)."""
    if times.size < 3:
        return np.zeros_like(acceleration)
    return np.gradient(acceleration, times, axis=0, edge_order=2)


def task_quantities(samples: TaskSamples) -> dict[str, np.ndarray]:
    """{linear_velocity, angular_velocity, linear_acceleration, angular_acceleration: (K,) norms} of a timed motion."""
    return {
        "linear_velocity": np.linalg.norm(samples.linear_velocity, axis=1),
        "angular_velocity": np.linalg.norm(samples.angular_velocity, axis=1),
        "linear_acceleration": np.linalg.norm(samples.linear_acceleration, axis=1),
        "angular_acceleration": np.linalg.norm(samples.angular_acceleration, axis=1),
    }


class TaskPlan:
    """A task plan: the robot, the path, the timing law and the joint motion, with its report.

    Attributes: request, robot, task (the robot's task), path, law (s(t), a PiecewisePolynomial), law_description,
    mapping, times (K,), target (TaskSamples, timed), achieved (TaskSamples by FK), joints (JointSamples),
    ik (planner.robots.IKPath of the IK solves), knot_times (joint_spline: the IK instants), joint_plan (joint_spline:
    the planner.Plan), sigma (K,) sigma_min(J), singularity (dict), limits / position_bounds / limit_sources,
    peaks {quantity: (values (dof,), times (dof,))}, task_peaks, limits_check (dict), time_scaling (dict or None)."""

    def __init__(self, request: TaskPlanRequest, robot: Robot, law=None):
        self.request, self.robot = request, robot
        self._start = None  # the initial configuration found when the request gives none
        self.space = path_space(request)
        self.task = robot_task(robot, self.space)
        check_task_rows(robot, self.task, request.task_space)
        self.mapping = request.mapping
        self.poses = path_poses(request, robot)
        self.path = build_path(request, robot)
        if law is None:
            law, self.law_description = timing_law(request.timing, self.path)
        else:
            self.law_description = None
        self.law = law
        self.limits, self.position_bounds, self.limit_sources = joint_limits(robot, request)
        if self.limit_sources.get("position") == "body":  # the IK honours the body's bounds: a copy of the robot with them
            robot = self.robot = with_position_limits(robot, self.position_bounds)
        self.task_limits = request.task_limits.given() if request.task_limits is not None else {}
        self._check_space()
        self.times = self._sample_times()
        self.joint_plan = None
        if self.mapping == "pointwise":
            self._pointwise()
        else:
            self._joint_spline()
        self._report()

    # ---------- construction ----------

    def _check_space(self) -> None:
        if self.request.initial_configuration is not None and len(self.request.initial_configuration) != self.robot.dof:
            raise InvalidProblem(
                f"initial_configuration has {len(self.request.initial_configuration)} values but {self.robot.name} has {self.robot.dof} joints",
                loc=("initial_configuration",),
            )
        if self.space == "planar" and not self.robot.planar:
            raise InvalidProblem(
                f"task_space 'planar' needs a robot that moves in its base xy plane; {self.robot.name} does not: use 'position' or 'pose'",
                loc=("task_space",),
            )
        if self.task == "planar_position":  # a planar robot's tip stays in the plane z = c of its base
            plane = float(self.robot.forward(self.initial_configuration())[2, 3])
            for i, pose in enumerate(self.poses):
                if abs(pose.position[2] - plane) > 1e-9 * max(1.0, abs(plane)):
                    raise InvalidProblem(
                        f"pose {i} of the path has z = {float(pose.position[2])!r} but {self.robot.name} is planar: its tip moves in the plane "
                        f"z = {plane:.12g} of its base; give z = {plane:.12g}",
                        loc=("path",),
                    )

    def _sample_times(self) -> np.ndarray:
        start, end = self.law.start_time, self.law.end_time
        request = self.request
        times = sample_times(request, start, end)
        if times.size > MAX_TASK_IK_SAMPLES:
            raise InvalidProblem(
                f"the task plan has {times.size} sample instants, above the cap {MAX_TASK_IK_SAMPLES} (PLANNER_MAX_TASK_SAMPLES): "
                "each is an inverse kinematics solve; give fewer samples or a longer sample_period",
                loc=("samples",) if request.sample_period is None else ("sample_period",),
            )
        return times

    def initial_configuration(self) -> np.ndarray:
        """The request's; else one that reaches the path's first pose, found from the middle of the position
        ranges (0 clipped into a range open on a side) and, failing that, from START_RESTARTS random
        configurations (a fixed seed, so the answer is repeatable); else that middle."""
        if self.request.initial_configuration is not None:
            return np.array(self.request.initial_configuration, dtype=float)
        if self._start is None:
            from ..robots import inverse_kinematics

            lower, upper = self.robot.position_limits[:, 0], self.robot.position_limits[:, 1]
            bounded = np.isfinite(lower) & np.isfinite(upper)
            middle = np.clip(0.0, lower, upper)
            middle[bounded] = (lower[bounded] + upper[bounded]) / 2
            first = targets_of(self.target_at(np.array([self.law.start_time])), self.task)[0]
            options = self.request.ik
            found = inverse_kinematics(
                self.robot, first, self.task, middle, tolerance=options.tolerance, max_iterations=options.max_iterations, restarts=START_RESTARTS
            )
            self._start = found.q if found.converged else middle
        return self._start

    def target_at(self, times: np.ndarray) -> TaskSamples:
        """The timed task motion (target) at instants (K,)."""
        values = self.law.evaluate_orders(times, 3)  # (3, K, 1)
        s, rate, acceleration = values[0][:, 0], values[1][:, 0], values[2][:, 0]
        return self.path.evaluate(s).timed(rate, acceleration)

    def _solve_ik(self, target: TaskSamples, times: np.ndarray, start: np.ndarray):
        return follow_path(self.robot, targets_of(target, self.task), self.task, start, times, self.request.ik)

    def _pointwise(self) -> None:
        times = self.times
        self.ik_notes = []
        self.target = self.target_at(times)
        if times.size >= FOLLOW_SAMPLES:
            self.ik, self.ik_times = self._solve_ik(self.target, times, self.initial_configuration()), times
            q = self.ik.q
        else:  # few samples: the IK follows the path through FOLLOW_SAMPLES instants, so a jump between samples is a real switch
            dense = merged_times(np.linspace(times[0], times[-1], FOLLOW_SAMPLES), times)
            self.ik, self.ik_times = self._solve_ik(self.target_at(dense), dense, self.initial_configuration()), dense
            q = self.ik.q[np.searchsorted(dense, times)]
        null_velocity = null_acceleration = None
        if self.ik.q.shape[0] >= 3:  # the self-motion of the IK path, for redundant robots and at singularities
            at = np.searchsorted(self.ik_times, times)
            rates = np.gradient(self.ik.q, self.ik_times, axis=0, edge_order=2)
            null_velocity, null_acceleration = rates[at], np.gradient(rates, self.ik_times, axis=0, edge_order=2)[at]
        velocity, acceleration, self.sigma = joint_derivatives(
            self.robot, self.task, q, self.target.velocity, self.target.acceleration, null_velocity, null_acceleration
        )
        self.joints = JointSamples(times, q, velocity, acceleration, _jerk(times, acceleration))
        self.knot_times = times
        self._note_jumps()

    def _note_jumps(self) -> None:
        """A note naming the jumps of the IK path (``ik.branch_switches``): the joint path is not continuous there."""
        switches = self.ik.branch_switches
        if switches:
            instants = ", ".join(f"t = {s.time:.6g} s (joint {s.joint}, {s.jump:.3g})" for s in switches[:5]) + (" ..." if len(switches) > 5 else "")
            self.ik_notes.append(
                f"the joint path jumps {len(switches)} time(s), at {instants}: it is not continuous there, and the samples' "
                "velocities and accelerations across a jump are finite differences of it, not a motion the robot can make"
            )

    def _joint_spline(self) -> None:
        from ..plan import solve

        request = self.request
        options = request.joint_spline
        method = options.method if options is not None else "cubic_spline"
        if options is not None and options.knots is not None:
            knot_times = np.linspace(self.law.start_time, self.law.end_time, options.knots)
        elif self.path.kind == "waypoints":
            knot_times = np.array(request.path.times, dtype=float)
        else:
            knot_times = np.array([self.law.start_time, self.law.end_time])
        knot_times[0], knot_times[-1] = self.law.start_time, self.law.end_time
        knot_target = self.target_at(knot_times)
        q_knots = self._knot_configurations(knot_times)
        ends = np.array([0, -1])
        velocity, _, _ = joint_derivatives(self.robot, self.task, q_knots[ends], knot_target.velocity[ends], knot_target.acceleration[ends])
        body = {
            "method": method,
            "times": knot_times.tolist(),
            "positions": q_knots.tolist(),
            "start_velocity": velocity[0].tolist(),
            "end_velocity": velocity[1].tolist(),
            "time_scaling": request.time_scaling or ("report" if self._any_limits() else "none"),
            **(options.options if options is not None else {}),
        }
        if method == "cubic_spline" and body.get("boundary", "clamped") != "clamped":
            body.pop("start_velocity"), body.pop("end_velocity")
        limits = {q: v.tolist() for q, v in self.limits.items()}
        if self.position_bounds is not None:
            limits["position"] = self.position_bounds.T.tolist()
        if limits:
            body["limits"] = limits
        if request.sample_period is not None:
            body["sample_period"] = request.sample_period
        else:
            body["samples"] = request.samples or len(self.times)
        self.joint_body = body
        self.joint_plan = solve(body)
        trajectory = self.joint_plan.trajectory
        if self.joint_plan.time_scaling is not None and self.joint_plan.time_scaling.applied:
            self.law = self.law.scale_time(self.joint_plan.time_scaling.factor)
        times = sample_times(self.joint_plan.problem, trajectory.start_time, trajectory.end_time)
        self.times = times
        values = trajectory.evaluate_orders(times, 4)
        self.joints = JointSamples(times, values[0], values[1], values[2], values[3])
        self.target = self.target_at(times)
        self.sigma = np.array([float(self.robot.singular_values(qk, self.task)[-1]) for qk in values[0]])
        self.knot_times = knot_times

    def _knot_configurations(self, knot_times: np.ndarray) -> np.ndarray:
        """(N, dof) IK at the knots, followed along the task path: IK at the sample instants and the knots together,
        warm-started, so the knots are on one branch and a switch between them is reported (``ik``). When the path
        between the knots leaves the reachable set, the knots alone are solved (a note says so)."""
        from ..errors import Unreachable

        self.ik_notes = []
        dense = merged_times(np.linspace(self.law.start_time, self.law.end_time, max(self.times.size, FOLLOW_SAMPLES)), knot_times)
        start = self.initial_configuration()
        try:
            path = self._solve_ik(self.target_at(dense), dense, start)
        except Unreachable as error:
            self.ik_notes.append(f"the task path between the knots is not reachable everywhere ({error.message}); the knots were solved alone")
            self.ik = self._solve_ik(self.target_at(knot_times), knot_times, start)
            self.ik_times = knot_times
            # knots alone are too far apart for the first-order test of the task motion: the threshold only
            self.ik.branch_switches = [s for s in self.ik.branch_switches if s.jump > self.ik.threshold]
            return self.ik.q
        self.ik, self.ik_times = path, dense
        self._note_jumps()
        return path.q[np.searchsorted(dense, knot_times)]

    def _pointwise_sigma(self, t: float) -> float:
        """sigma_min(J) at any instant of the pointwise motion: IK at r(t), warm-started from the nearest sample."""
        from ..robots import inverse_kinematics

        k = int(np.argmin(np.abs(self.times - t)))
        target = targets_of(self.target_at(np.array([t])), self.task)[0]
        options = self.request.ik
        result = inverse_kinematics(
            self.robot,
            target,
            self.task,
            self.joints.position[k],
            tolerance=options.tolerance,
            max_iterations=options.max_iterations,
            closed_form=False,
        )
        return float(self.robot.singular_values(result.q, self.task)[-1]) if result.converged else float(self.sigma[k])

    def _any_limits(self) -> bool:
        return bool(self.limits) or bool(self.task_limits)

    # ---------- report ----------

    def _report(self) -> None:
        joints, times = self.joints, self.times
        self.achieved = achieved_task(self.robot, self.task, self.space, joints.position, joints.velocity, joints.acceleration, self.target)
        position_error, orientation_error = self.target.errors(self.achieved)
        self.position_error, self.orientation_error = position_error, orientation_error
        if self.joint_plan is not None:
            trajectory = self.joint_plan.trajectory

            def refine(t: float) -> float:
                return float(self.robot.singular_values(trajectory(np.array([t]), 0)[0], self.task)[-1])
        else:
            refine = self._pointwise_sigma
        self.singularity = singularity_report(times, self.sigma, self.request.singular_threshold, refine)
        if self.joint_plan is not None:
            plan = self.joint_plan
            self.peaks = {q: (np.asarray(v), np.asarray(t)) for q, (v, t) in plan.peak_table.items()}
        else:
            derivatives = {"velocity": joints.velocity, "acceleration": joints.acceleration, "jerk": joints.jerk}
            self.peaks = {q: _sampled_peak(derivatives[q], times) for q in QUANTITIES}
        self.task_peaks = {}
        for name, values in task_quantities(self.achieved).items():
            k = int(np.argmax(values)) if values.size else 0
            self.task_peaks[name] = (float(values[k]) if values.size else 0.0, float(times[k]))
        self.limits_check = self._limits_check()
        self.time_scaling = self._time_scaling()

    def _position_violations(self) -> list[dict]:
        if self.position_bounds is None:
            return []
        lower, upper = self.position_bounds
        q, times = self.joints.position, self.times
        out = []
        for j in range(self.robot.dof):
            inside = position_within(q[:, j], lower[j], upper[j])
            if not inside.all():
                low, high = int(np.argmin(q[:, j])), int(np.argmax(q[:, j]))
                if q[low, j] < lower[j]:
                    out.append({"joint": j, "quantity": "position", "peak": float(q[low, j]), "limit": float(lower[j]), "time": float(times[low])})
                if q[high, j] > upper[j]:
                    out.append({"joint": j, "quantity": "position", "peak": float(q[high, j]), "limit": float(upper[j]), "time": float(times[high])})
        return out

    def _limits_check(self) -> dict | None:
        if self.joint_plan is not None and not self.task_limits:
            check = self.joint_plan.limits_check
            if check is None:
                return None
            return {
                "satisfied": check.satisfied,
                "checked_by": "exact peaks of the joint plan",
                "violations": [
                    {"joint": v.joint, "quantity": v.quantity, "peak": v.peak, "limit": v.limit, "time": v.time} for v in check.violations
                ],
            }
        if not self.limits and self.position_bounds is None and not self.task_limits:
            return None
        violations = self._position_violations()
        for quantity, limit in self.limits.items():
            value, at = self.peaks[quantity]
            for j in range(self.robot.dof):
                if abs(value[j]) > limit[j] * (1 + LIMIT_TOLERANCE):
                    violations.append({"joint": j, "quantity": quantity, "peak": float(value[j]), "limit": float(limit[j]), "time": float(at[j])})
        for quantity, limit in self.task_limits.items():
            value, at = self.task_peaks[quantity]
            if value > limit * (1 + LIMIT_TOLERANCE):
                violations.append({"joint": None, "quantity": quantity, "peak": value, "limit": float(limit), "time": at})
        checked = "exact peaks of the joint plan" if self.joint_plan is not None else f"the {self.times.size} samples"
        return {"satisfied": not violations, "checked_by": checked, "violations": violations}

    def scaling_factor(self) -> tuple[float, dict | None]:
        """(k, binding): the minimal uniform factor of the timing law to the joint and task limits, and what sets it."""
        best, binding = 0.0, None
        for quantity, limit in self.limits.items():
            value, at = self.peaks[quantity]
            power = 1.0 / QUANTITY_ORDER[quantity]
            for j in range(self.robot.dof):
                if np.isfinite(limit[j]) and value[j]:
                    k = (abs(value[j]) / limit[j]) ** power
                    if k > best:
                        best, binding = k, {"joint": j, "quantity": quantity, "time": float(at[j])}
        for quantity, limit in self.task_limits.items():
            value, at = self.task_peaks[quantity]
            if value:
                k = (value / limit) ** (1.0 / TASK_QUANTITIES[quantity])
                if k > best:
                    best, binding = k, {"joint": None, "quantity": quantity, "time": at}
        return best, binding

    def _time_scaling(self) -> dict | None:
        mode = self.request.time_scaling or ("report" if self._any_limits() else "none")
        if mode == "none" or not (self.limits or self.task_limits):
            return None
        if self.joint_plan is not None and not self.task_limits:
            scaling = self.joint_plan.time_scaling
            if scaling is None:
                return None
            binding = None
            if scaling.binding is not None:
                bound = scaling.binding
                binding = {"joint": bound.joint, "quantity": bound.quantity, "time": bound.time, "scaled_time": bound.scaled_time}
            return {"factor": scaling.factor, "duration": scaling.duration, "binding": binding, "applied": scaling.applied, "notes": scaling.notes}
        factor, binding = self.scaling_factor()
        notes = []
        if binding is None:
            factor = 1.0
            notes.append("the motion is stationary: scaling is undefined, the duration is kept")
        start = self.law.start_time
        if binding is not None:
            binding["scaled_time"] = start + factor * (binding["time"] - start)
        if abs(self.law_description["start_rate"] if self.law_description else 0.0) > 0:
            notes.append("the timing law starts with a non-zero speed: uniform scaling divides it by the factor")
        for v in self._position_violations():
            notes.append(
                f"joint {v['joint']} position {v['peak']:.9g} at t={v['time']:.6g} is outside its bound {v['limit']:.9g}: uniform time scaling cannot change positions"
            )
        if self.joint_plan is None:
            notes.append(f"peaks over the {self.times.size} samples: the factor is the samples' (a peak between samples is not seen)")
        return {"factor": factor, "duration": factor * self.law.duration, "binding": binding, "applied": False, "notes": notes}

    # ---------- output ----------

    @property
    def start_time(self) -> float:
        return float(self.times[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def task_error(self) -> dict:
        """Worst task error by forward kinematics: over the IK solves (pointwise: every sample; joint_spline: the
        knots) and, for joint_spline, the deviation from the task path over the samples."""
        ik = self.ik.task_errors
        out = {
            "position": float(ik[:, 0].max()),
            "orientation": float(ik[:, 1].max()),
            "time": float(self.ik_times[int(np.argmax(ik.sum(axis=1)))]),
            "over": "the samples" if self.joint_plan is None else "the IK solves along the path (the knots among them)",
        }
        if self.joint_plan is None:
            out["position"] = max(out["position"], float(self.position_error.max()))
            out["orientation"] = max(out["orientation"], float(self.orientation_error.max()))
        else:
            k = int(np.argmax(self.position_error + self.orientation_error))
            out["path_deviation"] = {
                "position": float(self.position_error.max()),
                "orientation": float(self.orientation_error.max()),
                "time": float(self.times[k]),
                "note": "the joint spline meets the task path at the knots only: its distance from the path over the samples, by forward kinematics",
            }
        return out

    def response(self) -> dict:
        """The JSON of POST /v1/task-plan (numpy arrays as lists)."""
        from ..contract import response as plan_response
        from ..min_time import to_json_types

        robot = self.robot
        joints = self.joints
        target, achieved = self.target, self.achieved
        out = {
            "kind": "task_plan",
            "robot": {
                "name": robot.name,
                "dof": robot.dof,
                "joint_names": robot.joint_names,
                "joint_types": robot.joint_types,
                "tip_frame": robot.tip_frame,
            },
            "task_space": self.request.task_space,
            "mapping": self.mapping,
            "path": self.path.describe(),
            "timing": {k: v for k, v in (self.law_description or {}).items() if k != "body"},
            "start_time": self.start_time,
            "duration": self.duration,
            "samples": {
                "time": joints.time,
                "position": joints.position,
                "velocity": joints.velocity,
                "acceleration": joints.acceleration,
                "jerk": joints.jerk,
            },
            "task_samples": {
                "target": _task_json(target, with_acceleration=True),
                "achieved": _task_json(achieved, with_acceleration=True),
                "position_error": self.position_error,
                "orientation_error": self.orientation_error,
            },
            "task_error": self.task_error(),
            "ik": {
                "knots": self.knot_times,
                "iterations": {
                    "total": int(self.ik.iterations.sum()),
                    "max": int(self.ik.iterations.max()),
                    "mean": float(self.ik.iterations.mean()),
                },
                "residual_max": float(self.ik.residuals.max()),
                "branch_jump_threshold": self.ik.threshold,
                "branch_switches": [s.as_dict() for s in self.ik.branch_switches],
                "notes": self.ik_notes,
            },
            "singularity": {**self.singularity, "samples": self.sigma},
            "peaks": {q: [{"joint": j, "value": float(v[j]), "time": float(t[j])} for j in range(robot.dof)] for q, (v, t) in self.peaks.items()},
            "peaks_from": "samples" if self.joint_plan is None else "exact",
            "task_peaks": {name: {"value": v, "time": t} for name, (v, t) in self.task_peaks.items()},
            "limits": {
                **{q: v for q, v in self.limits.items()},
                **({"position": self.position_bounds.T} if self.position_bounds is not None else {}),
                **({"task": self.task_limits} if self.task_limits else {}),
                "sources": self.limit_sources,
            },
            "limits_check": self.limits_check,
            "time_scaling": self.time_scaling,
        }
        if self.space == "pose":
            out["orientation_format"] = "quaternion [x, y, z, w] (scalar last); angular velocity omega in the world frame (rad/s)"
        if self.space == "planar":
            out["orientation_format"] = "angle phi (rad) of the tip's x axis about the base z axis"
        if self.joint_plan is not None:
            out["joint_plan"] = plan_response(self.joint_plan)
            out["joint_plan"].pop("samples", None)
        return _finite_json(to_json_types(out))


def _task_json(samples: TaskSamples, with_acceleration: bool = False) -> dict:
    out = {"position": samples.position}
    if samples.angle is not None:
        out["angle"] = samples.angle
    if samples.rotation is not None:
        from scipy.spatial.transform import Rotation

        quaternions = Rotation.from_matrix(samples.rotation).as_quat()
        flips = np.concatenate([[False], np.einsum("ij,ij->i", quaternions[1:], quaternions[:-1]) < 0])
        quaternions[np.logical_xor.accumulate(flips)] *= -1
        out["orientation"] = quaternions
    out["velocity"] = samples.velocity
    if with_acceleration:
        out["acceleration"] = samples.acceleration
    return out


def _finite_json(value):
    """Replace non-finite floats (an absent limit is inf) by None, recursively: JSON has no inf."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_json(v) for v in value]
    return value


def solve_task_plan(request: TaskPlanRequest) -> TaskPlan:
    """Plan a validated request; applies the uniform time scaling when ``time_scaling`` is "apply"."""
    robot = robot_from_spec(request.robot)
    plan = TaskPlan(request, robot)
    if request.time_scaling == "apply" and plan.joint_plan is None and plan.time_scaling is not None and plan.time_scaling["binding"] is not None:
        factor = plan.time_scaling["factor"]
        scaled = TaskPlan(request, robot, law=plan.law.scale_time(factor))
        scaled.law_description = {
            **plan.law_description,
            "duration": scaled.law.duration,
            "start_rate": plan.law_description["start_rate"] / factor,
            "end_rate": plan.law_description["end_rate"] / factor,
        }
        scaled.time_scaling = {**plan.time_scaling, "applied": True}
        return scaled
    return plan


def task_plan(body) -> TaskPlan:
    """Validate a task-plan body and plan it (``planner.task_plan``). Raises InvalidProblem, Unreachable (an IK target
    out of reach: its time, pose and residual)."""
    return solve_task_plan(parse_task_plan(body))


def task_plan_response(body) -> dict:
    """The JSON of POST /v1/task-plan for a body."""
    return task_plan(body).response()
