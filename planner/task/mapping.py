"""How a task plan maps its timed task path to the joints: two strategies, each returning an immutable result.

    result = MAPPINGS[request.mapping].map(setting)     # a PointwiseResult or a JointSplineResult

- ``PointwiseMapping`` (seed 002): inverse kinematics at every sample instant (``follow_path``, warm-started,
  ``initial_configuration`` picking the branch, position limits honoured, a redundant robot's self-motion away from
  its limits); q' = J^+ r' + N v0 and q'' = J^+ (r'' - J' q') + N a0, v0 and a0 the IK path's own finite-difference
  rates (``planner.task.kinematics``). Peaks over the samples, jerk by differentiating the sampled q''.
- ``JointSplineMapping`` (seed 004): inverse kinematics at the path's poses (or ``joint_spline.knots`` instants),
  followed along the path so the knots are on one branch, then a joint-space family (``Family.task_space``,
  ``planner.solve``) through them with the boundary joint velocities J^+ r'; the joint plan's exact peaks, limit
  check and time scaling are the answer's.

Each result says what differs between the two: how sigma_min(J) is refined between samples, the peaks, the limit
check and time scaling of its own (the joint plan's), the task error and the response's extra fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..contract import response
from ..errors import Unreachable
from ..limits import QUANTITIES
from ..plan import solve
from ..robots import IKPath, Robot, inverse_kinematics, inverse_kinematics_along
from ..sampling import sample_times
from .kinematics import joint_derivatives, targets_of
from .paths import TaskSamples
from .schema import JointSpline, TaskPlanRequest
from .timing import TimedPath

FOLLOW_SAMPLES = 201
"""The IK follows the task path through at least this many instants (joint_spline: to keep the knots on one branch;
pointwise with fewer samples: so that a jump between two of them is a branch switch, not a coarse sampling)."""
MAX_BRANCH_REPAIRS = 8
"""Jumps re-solved from the previous sample without the closed form, at most this many per path."""


@dataclass(frozen=True)
class JointSamples:
    """time (K,) [s]; position, velocity, acceleration, jerk (K, dof) in the joints' units (rad or m per s^r)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class MappingSetting:
    """What a mapping reads: the request, the robot (with the body's position bounds), its task, the timed path,
    the sample instants times (K,) [s], the initial configuration start (dof,), the joint limits {quantity: (dof,)},
    position_bounds (2, dof) or None, and the time scaling mode ("none" | "report" | "apply")."""

    request: TaskPlanRequest
    robot: Robot
    task: str
    motion: TimedPath
    times: np.ndarray
    start: np.ndarray
    limits: dict[str, np.ndarray]
    position_bounds: np.ndarray | None
    time_scaling: str

    def solve_ik(self, times: np.ndarray, start: np.ndarray) -> IKPath:
        """IK along the timed path at instants (K,), warm-started from start (``follow_path``)."""
        return follow_path(self.robot, targets_of(self.motion.at(times), self.task), self.task, start, times, self.request.ik)


def follow_path(robot: Robot, targets: np.ndarray, task: str, start: np.ndarray, times: np.ndarray, options) -> IKPath:
    """IK along targets (planner.robots.inverse_kinematics_along), warm-started from ``start``, every jump (a step above
    ``options.branch_jump``, or one the task motion does not explain) kept only if it is real: a closed form picks one
    of a continuum of solutions at a singular target (the RP robot at its base: any q1), so the samples from the one
    before a jump on are solved again by the numerical iteration alone; the jump stays (and is reported) when that
    does not remove it."""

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


def jump_notes(ik: IKPath) -> list[str]:
    """A note naming the jumps of the IK path (``ik.branch_switches``): the joint path is not continuous there."""
    switches = ik.branch_switches
    if not switches:
        return []
    instants = ", ".join(f"t = {s.time:.6g} s (joint {s.joint}, {s.jump:.3g})" for s in switches[:5]) + (" ..." if len(switches) > 5 else "")
    return [
        f"the joint path jumps {len(switches)} time(s), at {instants}: it is not continuous there, and the samples' "
        "velocities and accelerations across a jump are finite differences of it, not a motion the robot can make"
    ]


def sampled_peak(values: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signed value at max |x| per column, its instant) of samples (K, n)."""
    index = np.argmax(np.abs(values), axis=0)
    columns = np.arange(values.shape[1])
    return values[index, columns], times[index]


def sampled_jerk(times: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """d q''/dt by second-order finite differences of the samples (zeros for fewer than 3 samples)."""
    if times.size < 3:
        return np.zeros_like(acceleration)
    return np.gradient(acceleration, times, axis=0, edge_order=2)


@dataclass(frozen=True)
class MappedMotion:
    """What both mappings give. times (K,) [s] (the samples); target (TaskSamples, timed); joints (JointSamples);
    sigma (K,) sigma_min(J); ik (IKPath) at ik_times; ik_notes; knot_times; motion (the timed path)."""

    setting: MappingSetting
    times: np.ndarray
    target: TaskSamples
    joints: JointSamples
    sigma: np.ndarray
    ik: IKPath
    ik_times: np.ndarray
    ik_notes: list[str]
    knot_times: np.ndarray
    motion: TimedPath


@dataclass(frozen=True)
class PointwiseResult(MappedMotion):
    """IK at every sample (MappedMotion; knot_times: the samples)."""

    joint_plan: ClassVar[None] = None
    peaks_from: ClassVar[str] = "samples"
    rescalable: ClassVar[bool] = True
    """The uniform time scaling of the timing law (``time_scaling: "apply"``) replans this mapping."""

    def sigma_at(self, t: float) -> float:
        """sigma_min(J) at any instant: IK at r(t), warm-started from the nearest sample."""
        setting = self.setting
        k = int(np.argmin(np.abs(self.times - t)))
        target = targets_of(setting.motion.at(np.array([t])), setting.task)[0]
        options = setting.request.ik
        result = inverse_kinematics(
            setting.robot,
            target,
            setting.task,
            self.joints.position[k],
            tolerance=options.tolerance,
            max_iterations=options.max_iterations,
            closed_form=False,
        )
        return float(setting.robot.singular_values(result.q, setting.task)[-1]) if result.converged else float(self.sigma[k])

    def peaks(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{quantity: (values (dof,), times (dof,))}: the largest |value| over the samples."""
        joints = self.joints
        derivatives = {"velocity": joints.velocity, "acceleration": joints.acceleration, "jerk": joints.jerk}
        return {q: sampled_peak(derivatives[q], self.times) for q in QUANTITIES}

    @property
    def checked_by(self) -> str:
        return f"the {self.times.size} samples"

    def own_limits_check(self, task_limits: dict) -> tuple[bool, dict | None]:
        """(True, check) when the mapping has its own limit check; the pointwise one has none (the samples' is built)."""
        return False, None

    def own_time_scaling(self, task_limits: dict) -> tuple[bool, dict | None]:
        """(True, scaling) when the mapping has its own time scaling; the pointwise one has none."""
        return False, None

    def scaling_notes(self) -> list[str]:
        return [f"peaks over the {self.times.size} samples: the factor is the samples' (a peak between samples is not seen)"]

    def task_error(self, position_error: np.ndarray, orientation_error: np.ndarray) -> dict:
        """Worst task error by forward kinematics over the samples."""
        ik = self.ik.task_errors
        return {
            "position": max(float(ik[:, 0].max()), float(position_error.max())),
            "orientation": max(float(ik[:, 1].max()), float(orientation_error.max())),
            "time": float(self.ik_times[int(np.argmax(ik.sum(axis=1)))]),
            "over": "the samples",
        }

    def response_fields(self) -> dict:
        return {}


class PointwiseMapping:
    """IK at every sample instant (through FOLLOW_SAMPLES instants at least)."""

    def map(self, setting: MappingSetting) -> PointwiseResult:
        times = setting.times
        target = setting.motion.at(times)
        if times.size >= FOLLOW_SAMPLES:
            ik, ik_times = setting.solve_ik(times, setting.start), times
            q = ik.q
        else:  # few samples: the IK follows the path through FOLLOW_SAMPLES instants, so a jump between samples is a real switch
            dense = merged_times(np.linspace(times[0], times[-1], FOLLOW_SAMPLES), times)
            ik, ik_times = setting.solve_ik(dense, setting.start), dense
            q = ik.q[np.searchsorted(dense, times)]
        null_velocity = null_acceleration = None
        if ik.q.shape[0] >= 3:  # the self-motion of the IK path, for redundant robots and at singularities
            at = np.searchsorted(ik_times, times)
            rates = np.gradient(ik.q, ik_times, axis=0, edge_order=2)
            null_velocity, null_acceleration = rates[at], np.gradient(rates, ik_times, axis=0, edge_order=2)[at]
        velocity, acceleration, sigma = joint_derivatives(
            setting.robot, setting.task, q, target.velocity, target.acceleration, null_velocity, null_acceleration
        )
        joints = JointSamples(times, q, velocity, acceleration, sampled_jerk(times, acceleration))
        return PointwiseResult(setting, times, target, joints, sigma, ik, ik_times, jump_notes(ik), times, setting.motion)


@dataclass(frozen=True)
class JointSplineResult(MappedMotion):
    """IK at the knots, a joint-space family through them (MappedMotion: times are the joint plan's samples,
    knot_times (N,) the knots, motion's law scaled as the joint plan's when that was applied); joint_body (the
    family's body); joint_plan (planner.Plan)."""

    joint_body: dict
    joint_plan: object
    peaks_from: ClassVar[str] = "exact"
    rescalable: ClassVar[bool] = False
    """The joint plan applies its own time scaling."""
    checked_by: ClassVar[str] = "exact peaks of the joint plan"

    def sigma_at(self, t: float) -> float:
        """sigma_min(J) at any instant of the joint plan."""
        setting = self.setting
        return float(setting.robot.singular_values(self.joint_plan.trajectory(np.array([t]), 0)[0], setting.task)[-1])

    def peaks(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{quantity: (values (dof,), times (dof,))}: the joint plan's exact peaks."""
        return {q: (np.asarray(v), np.asarray(t)) for q, (v, t) in self.joint_plan.peak_lists.items()}

    def own_limits_check(self, task_limits: dict) -> tuple[bool, dict | None]:
        """(True, the joint plan's check as JSON) unless task limits ask for the samples' check."""
        if task_limits:
            return False, None
        check = self.joint_plan.limits_check
        if check is None:
            return True, None
        violations = [{"joint": v.joint, "quantity": v.quantity, "peak": v.peak, "limit": v.limit, "time": v.time} for v in check.violations]
        return True, {"satisfied": check.satisfied, "checked_by": self.checked_by, "violations": violations}

    def own_time_scaling(self, task_limits: dict) -> tuple[bool, dict | None]:
        """(True, the joint plan's time scaling as JSON) unless task limits ask for the samples' factor."""
        if task_limits:
            return False, None
        scaling = self.joint_plan.time_scaling
        if scaling is None:
            return True, None
        binding = None
        if scaling.binding is not None:
            bound = scaling.binding
            binding = {"joint": bound.joint, "quantity": bound.quantity, "time": bound.time, "scaled_time": bound.scaled_time}
        return True, {"factor": scaling.factor, "duration": scaling.duration, "binding": binding, "applied": scaling.applied, "notes": scaling.notes}

    def scaling_notes(self) -> list[str]:
        return []

    def task_error(self, position_error: np.ndarray, orientation_error: np.ndarray) -> dict:
        """Worst task error over the IK solves (the knots among them) and the spline's deviation from the path over the samples."""
        ik = self.ik.task_errors
        k = int(np.argmax(position_error + orientation_error))
        return {
            "position": float(ik[:, 0].max()),
            "orientation": float(ik[:, 1].max()),
            "time": float(self.ik_times[int(np.argmax(ik.sum(axis=1)))]),
            "over": "the IK solves along the path (the knots among them)",
            "path_deviation": {
                "position": float(position_error.max()),
                "orientation": float(orientation_error.max()),
                "time": float(self.times[k]),
                "note": "the joint spline meets the task path at the knots only: its distance from the path over the samples, by forward kinematics",
            },
        }

    def response_fields(self) -> dict:
        """{"joint_plan": the joint plan's response without its samples (the task plan's are the same instants)}."""
        body = response(self.joint_plan)
        body.pop("samples", None)
        return {"joint_plan": body}


class JointSplineMapping:
    """IK at the knots (followed along the path), then the family ``joint_spline.method`` through them."""

    def map(self, setting: MappingSetting) -> JointSplineResult:
        request, law = setting.request, setting.motion.law
        options = request.joint_spline if request.joint_spline is not None else JointSpline()
        if options.knots is not None:
            knot_times = np.linspace(law.start_time, law.end_time, options.knots)
        elif setting.motion.path.kind == "waypoints":
            knot_times = np.array(request.path.times, dtype=float)
        else:
            knot_times = np.array([law.start_time, law.end_time])
        knot_times[0], knot_times[-1] = law.start_time, law.end_time
        knot_target = setting.motion.at(knot_times)
        ik, ik_times, ik_notes, q_knots = self.knot_ik(setting, knot_times)
        ends = np.array([0, -1])
        velocity, _, _ = joint_derivatives(setting.robot, setting.task, q_knots[ends], knot_target.velocity[ends], knot_target.acceleration[ends])
        body = joint_body(setting, options, knot_times, q_knots, velocity)
        joint_plan = solve(body)
        motion = setting.motion
        if joint_plan.time_scaling is not None and joint_plan.time_scaling.applied:
            motion = motion.time_scaled(joint_plan.time_scaling.factor)
        trajectory = joint_plan.trajectory
        times = sample_times(joint_plan.problem, trajectory.start_time, trajectory.end_time)
        values = trajectory.evaluate_orders(times, 4)
        joints = JointSamples(times, values[0], values[1], values[2], values[3])
        sigma = np.array([float(setting.robot.singular_values(qk, setting.task)[-1]) for qk in values[0]])
        target = motion.at(times)
        return JointSplineResult(setting, times, target, joints, sigma, ik, ik_times, ik_notes, knot_times, motion, body, joint_plan)

    @staticmethod
    def knot_ik(setting: MappingSetting, knot_times: np.ndarray) -> tuple[IKPath, np.ndarray, list[str], np.ndarray]:
        """(IK path, its instants, notes, the knot configurations (N, dof)): IK at the sample instants and the knots together, warm-started, so the knots
        are on one branch and a switch between them is reported. When the path between the knots leaves the
        reachable set, the knots alone are solved (a note says so)."""
        law = setting.motion.law
        dense = merged_times(np.linspace(law.start_time, law.end_time, max(setting.times.size, FOLLOW_SAMPLES)), knot_times)
        try:
            path = setting.solve_ik(dense, setting.start)
        except Unreachable as error:
            note = f"the task path between the knots is not reachable everywhere ({error.message}); the knots were solved alone"
            ik = setting.solve_ik(knot_times, setting.start)
            # knots alone are too far apart for the first-order test of the task motion: the threshold only
            ik.branch_switches = [s for s in ik.branch_switches if s.jump > ik.threshold]
            return ik, knot_times, [note], ik.q
        return path, dense, jump_notes(path), path.q[np.searchsorted(dense, knot_times)]


def joint_body(setting: MappingSetting, options: JointSpline, knot_times: np.ndarray, q_knots: np.ndarray, end_velocity: np.ndarray) -> dict:
    """The plan body of the joint-space family through the knot configurations q_knots (N, dof) at knot_times (N,),
    with the boundary joint velocities end_velocity (2, dof), the joint limits and the request's sampling."""
    request = setting.request
    body = {
        "method": options.method,
        "times": knot_times.tolist(),
        "positions": q_knots.tolist(),
        "start_velocity": end_velocity[0].tolist(),
        "end_velocity": end_velocity[1].tolist(),
        "time_scaling": setting.time_scaling,
        **options.options,
    }
    if body.get("boundary", "clamped") != "clamped":  # natural or periodic ends: no end velocities to give
        body.pop("start_velocity"), body.pop("end_velocity")
    limits = {q: v.tolist() for q, v in setting.limits.items()}
    if setting.position_bounds is not None:
        limits["position"] = setting.position_bounds.T.tolist()
    if limits:
        body["limits"] = limits
    if request.sample_period is not None:
        body["sample_period"] = request.sample_period
    else:
        body["samples"] = request.samples or len(setting.times)
    return body


MAPPINGS: dict[str, PointwiseMapping | JointSplineMapping] = {"pointwise": PointwiseMapping(), "joint_spline": JointSplineMapping()}
"""{request.mapping: strategy}."""
