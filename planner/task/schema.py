"""Request model of a task plan (``planner.task.solve``, ``planner.task_plan``, POST /v1/task-plan).

    {"robot": "rpr-planar" | {"dh": ...} | {"urdf": ..., "tip": ...},
     "task_space": "planar" | "position" | "pose",
     "path": {"type": "line", "start": pose, "goal": pose}
           | {"type": "waypoints", "times": [t_0, ..., t_N], "poses": [pose, ...]},
     "timing": {"law": "quintic" | "cubic" | "linear" | "spline", "duration": T, "start_time": t0,
                "start_speed": {"path" | "linear" | "angular": ...}, "end_speed": {...}, "speed": {...}},
     "mapping": "pointwise" | "joint_spline", "joint_spline": {"method", "knots", "options"},
     "initial_configuration": [q...], "ik": {...}, "limits": {...}, "task_limits": {...},
     "singular_threshold": 1e-3, "samples": 101 | "sample_period": dt, "time_scaling": "report" | "apply" | "none"}

A pose: planar ``{"position": [x, y], "angle": phi}`` or ``[x, y, phi]``; position ``[x, y, z]`` or
``{"position": [x, y, z]}``; pose ``{"position": [x, y, z], "orientation": {"quaternion": [x, y, z, w]} |
{"matrix": [[...], [...], [...]]} | {"euler": [a1, a2, a3], "sequence": "YXY", "degrees": false}}``
(``planner.task.orientation`` states the conventions: scalar-last quaternions; upper-case Euler sequences
intrinsic, lower-case extrinsic). Lengths in metres, angles in radians, times in seconds: a robot's units.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Strict, Tag, model_validator

from ..caps import CAPS
from ..families import FAMILIES
from ..robots.orientation import ORIENTATION_WORDS, RPY_SEQUENCE, euler_sequence_error, from_euler
from ..robots.schema import RobotSpec
from ..schema import Limits
from ..types import Number, PositiveNumber, StrictInt, check_times, rule_error
from . import orientation as orientations
from .paths import POSITION_DIMENSION, PoseValue

DEFAULT_SINGULAR_THRESHOLD = 1e-3
"""sigma_min(J) below this is reported ``singular`` (the Jacobian's units: m and rad)."""
MAX_TASK_SAMPLES = CAPS.max_task_samples
MAX_WAYPOINTS = min(CAPS.max_knots, CAPS.max_task_samples)
"""Poses of a waypoints path, and joint_spline knots: each is an inverse kinematics solve."""
"""Sample instants of one task plan: each is an inverse kinematics solve (PLANNER_MAX_TASK_SAMPLES)."""
TASK_SPACE_FAMILIES = tuple(name for name, family in FAMILIES.items() if family.task_space)
"""The joint-space families a joint_spline mapping may use (``Family.task_space`` in the registry)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Orientation(_Strict):
    """One orientation, given by exactly one of quaternion, matrix (alias rotation), euler (with sequence) or rpy: the words
    of a robot's base and tool too (``planner.robots.orientation``)."""

    model_config = ConfigDict(extra="forbid", serialize_by_alias=True)  # the field rotation_rows reads and dumps as "rotation"
    quaternion: Annotated[list[Number], Field(min_length=4, max_length=4)] | None = Field(None, description="[x, y, z, w], scalar last.")
    matrix: Annotated[list[Annotated[list[Number], Field(min_length=3, max_length=3)]], Field(min_length=3, max_length=3)] | None = Field(
        None, description="3x3 rotation matrix, as a list of rows (orthonormal within 1e-6, det +1)."
    )
    rotation_rows: Annotated[list[Annotated[list[Number], Field(min_length=3, max_length=3)]], Field(min_length=3, max_length=3)] | None = Field(
        None, alias="rotation", description="The same as matrix (the word a robot's base and tool use)."
    )
    euler: Annotated[list[Number], Field(min_length=3, max_length=3)] | None = Field(None, description="Euler angles [a1, a2, a3] about sequence.")
    rpy: Annotated[list[Number], Field(min_length=3, max_length=3)] | None = Field(
        None, description="[roll, pitch, yaw] in radians, URDF's fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll), euler with sequence 'xyz'."
    )
    sequence: str | None = Field(
        None, description="Euler axes: upper case intrinsic (moving axes, 'YXY': R = Ry(a1) Rx(a2) Ry(a3)), lower case extrinsic (fixed axes)."
    )
    degrees: Annotated[bool, Strict()] = Field(False, description="Euler angles in degrees (default radians).")

    @model_validator(mode="after")
    def _one(self):
        given = [name for name in ORIENTATION_WORDS if getattr(self, "rotation_rows" if name == "rotation" else name) is not None]
        if len(given) != 1:
            raise rule_error(
                "orientation",
                f"an orientation needs exactly one of quaternion, matrix (or rotation), euler (with sequence) or rpy, got {', '.join(given) or 'none'}",
            )
        if self.euler is None and (self.sequence is not None or "degrees" in self.model_fields_set):
            raise rule_error("orientation", "sequence and degrees go with euler angles only")
        if self.euler is not None:
            if self.sequence is None:
                raise rule_error("orientation", "euler angles need their axis sequence, e.g. 'YXY' (intrinsic) or 'zyx' (extrinsic)")
            error = euler_sequence_error(self.sequence)
            if error:
                raise rule_error("euler_sequence", error)
        try:
            self.__pydantic_private__ = {"_rotation": self._rotation()}
        except ValueError as error:
            raise rule_error("orientation", str(error)) from None
        return self

    def _rotation(self) -> np.ndarray:
        if self.quaternion is not None:
            return orientations.from_quaternion(self.quaternion)
        if self.matrix is not None or self.rotation_rows is not None:
            return orientations.from_matrix(self.matrix if self.matrix is not None else self.rotation_rows)
        if self.rpy is not None:
            return from_euler(self.rpy, RPY_SEQUENCE)
        return from_euler(self.euler, self.sequence, self.degrees)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) the rotation matrix."""
        return self.__pydantic_private__["_rotation"]


class Pose(_Strict):
    """A task-space pose: position, and angle (planar) or orientation (pose)."""

    position: Annotated[list[Number], Field(min_length=2, max_length=3)] = Field(description="[x, y] (planar) or [x, y, z] in m.")
    angle: Number | None = Field(None, description="planar: the angle phi of the tool about z, from the x axis (rad).")
    orientation: Orientation | None = Field(None, description="pose: the tool's orientation.")


def _pose_kind(value: Any) -> str:
    return "list" if isinstance(value, list) else "object"


PoseInput = Annotated[
    Annotated[Pose, Tag("object")] | Annotated[list[Number], Field(min_length=2, max_length=3), Tag("list")],
    Discriminator(_pose_kind),
    Field(description="A pose object, or a list: planar [x, y, phi], planar_position [x, y], position [x, y, z]."),
]


def pose_value(space: str, pose, where: str) -> PoseValue:
    """A request pose as a PoseValue of the task space; raises a rule error naming ``where``.

    planar_position: (x, y), or (x, y, z) with z on the robot's plane; a missing z is NaN until the robot fills it
    (``planner.task.plan.build_path``)."""
    if space == "planar_position":
        if not isinstance(pose, list) and (pose.angle is not None or pose.orientation is not None):
            raise rule_error("pose", f"{where}: task_space 'planar_position' is the tip's (x, y) only: no angle or orientation")
        values = np.array(pose if isinstance(pose, list) else pose.position, dtype=float)
        return PoseValue(np.append(values, np.nan) if values.size == 2 else values)
    d = POSITION_DIMENSION[space]
    if isinstance(pose, list):
        if space == "pose":
            raise rule_error("pose", f"{where}: a pose needs an object with position and orientation, not a list")
        if len(pose) != 3:
            shape = "[x, y, phi]" if space == "planar" else "[x, y, z]"
            hint = "; a planar robot's [x, y] goes with task_space 'planar_position'" if space == "position" else ""
            raise rule_error("pose", f"{where} has {len(pose)} values but task_space '{space}' needs 3, {shape}{hint}")
        values = np.array(pose, dtype=float)
        return PoseValue(values[:2], float(values[2])) if space == "planar" else PoseValue(values)
    if len(pose.position) != d:
        raise rule_error("pose", f"{where}.position has {len(pose.position)} coordinates but task_space '{space}' needs {d}")
    if space == "planar":
        if pose.angle is None or pose.orientation is not None:
            raise rule_error("pose", f"{where}: a planar pose needs angle (phi, rad) and no orientation")
        return PoseValue(np.array(pose.position, dtype=float), float(pose.angle))
    if pose.angle is not None:
        raise rule_error("pose", f"{where}.angle is for task_space 'planar'; a 3-D pose gives orientation")
    if space == "pose":
        if pose.orientation is None:
            raise rule_error("pose", f"{where}: task_space 'pose' needs an orientation (quaternion, matrix or euler)")
        return PoseValue(np.array(pose.position, dtype=float), None, pose.orientation.rotation)
    if pose.orientation is not None:
        raise rule_error("pose", f"{where}.orientation is not part of task_space 'position'; use task_space 'pose'")
    return PoseValue(np.array(pose.position, dtype=float))


class LinePathModel(_Strict):
    """The straight line from start to goal: position linear, orientation by the geodesic (planar phi linear)."""

    type: Literal["line"]
    start: PoseInput
    goal: PoseInput


class WaypointsPathModel(_Strict):
    """A C2 curve through timed poses (positions by a cubic spline, orientations by a rotation spline)."""

    type: Literal["waypoints"]
    times: Annotated[list[Number], Field(min_length=2, max_length=MAX_WAYPOINTS, description="Waypoint times in s, increasing.")]
    poses: Annotated[list[PoseInput], Field(min_length=2, max_length=MAX_WAYPOINTS, description="One pose per time.")]


PathModel = Annotated[LinePathModel | WaypointsPathModel, Field(discriminator="type")]


class Speed(_Strict):
    """A speed along the path: ds/dt of the path parameter (s from 0 to 1), or the linear or angular speed."""

    path: Number | None = Field(None, description="ds/dt (1/s), s in [0, 1] along the whole path.")
    linear: Number | None = Field(None, description="Speed of the position along the path (m/s), signed: > 0 forward.")
    angular: Number | None = Field(None, description="Rotation speed along the path (rad/s), signed: > 0 forward.")

    @model_validator(mode="after")
    def _some(self):
        if self.path is None and self.linear is None and self.angular is None:
            raise rule_error("speed", "a speed needs path (ds/dt), linear (m/s) or angular (rad/s)")
        return self


class Timing(_Strict):
    """The timing law s(t) (``planner.task.timing``): a one-joint problem of an existing family."""

    law: Literal["quintic", "cubic", "linear", "spline"] | None = Field(
        None, description="quintic (line default, C2 with boundary accelerations), cubic, linear (constant speed), spline (waypoints: the only law)."
    )
    duration: PositiveNumber | None = Field(None, description="T (s), line paths: required unless law 'linear' gives speed.")
    start_time: Number = Field(0.0, description="t0 (s), line paths (waypoints carry their times).")
    speed: Speed | None = Field(None, description="law linear: the constant speed (linear or angular), instead of duration.")
    start_speed: Speed | None = Field(None, description="Speed at the start (default rest); several forms given must agree.")
    end_speed: Speed | None = Field(None, description="Speed at the end (default rest).")
    start_path_acceleration: Number = Field(0.0, description="law quintic: d2s/dt2 at the start (1/s^2).")
    end_path_acceleration: Number = Field(0.0, description="law quintic: d2s/dt2 at the end (1/s^2).")


class JointSpline(_Strict):
    """mapping joint_spline: inverse kinematics at the waypoints only, then a joint-space family through them."""

    method: Literal[TASK_SPACE_FAMILIES] = Field(TASK_SPACE_FAMILIES[0], description="The joint-space family through the IK configurations.")
    knots: StrictInt | None = Field(
        None, ge=2, le=MAX_WAYPOINTS, description="IK at this many instants evenly spaced in time (default: the path's poses)."
    )
    options: dict[str, Any] = Field(
        default_factory=dict, description="Further fields of the family's body (e.g. boundary, degree, minimize, enforce_limits)."
    )


RESERVED_JOINT_SPLINE_OPTIONS = ("method", "times", "positions", "limits", "samples", "sample_period", "start_velocity", "end_velocity")


class InverseKinematicsOptions(_Strict):
    """Options of the numerical inverse kinematics (``planner.robots``)."""

    tolerance: PositiveNumber = Field(1e-12, le=1e-3, description="Task residual at which a solve stops (m, rad).")
    max_iterations: StrictInt = Field(100, ge=1, le=10_000, description="Iterations per sample.")
    branch_jump: PositiveNumber = Field(0.5, description="A joint step between two samples above this (rad or m) is reported as a branch switch.")


class TaskLimits(_Strict):
    """Limits on the task motion: |linear velocity| (m/s), |angular velocity| (rad/s) and their accelerations."""

    linear_velocity: PositiveNumber | None = None
    angular_velocity: PositiveNumber | None = None
    linear_acceleration: PositiveNumber | None = None
    angular_acceleration: PositiveNumber | None = None

    def given(self) -> dict[str, float]:
        return {k: v for k, v in self.__dict__.items() if v is not None}


class TaskPlanRequest(_Strict):
    """A task-space path for a robot, timed by a timing law, mapped to its joints."""

    method: Literal["task_plan"] = Field("task_plan", description="The kind of body (names it in a /v1/min-time request).")
    robot: RobotSpec = Field(description="A catalogue name (GET /v1/robots), a DH table {dh, tool} or a URDF {urdf, tip}.")
    task_space: Literal["planar", "planar_position", "position", "pose"] = Field(
        description="planar (x, y, phi), planar_position (x, y of a planar robot), position (x, y, z) or pose (position and orientation)."
    )
    path: PathModel
    timing: Timing = Field(default_factory=Timing)
    mapping: Literal["pointwise", "joint_spline"] = Field(
        "pointwise", description="pointwise: IK at every sample (seed 002); joint_spline: IK at the waypoints, then a joint spline (seed 004)."
    )
    joint_spline: JointSpline | None = None
    initial_configuration: Annotated[list[Number], Field(min_length=1, max_length=CAPS.max_joints)] | None = Field(
        None, description="Joint configuration the first IK starts from: chooses the branch (default: the robot's neutral one)."
    )
    ik: InverseKinematicsOptions = Field(default_factory=InverseKinematicsOptions)
    limits: Limits | None = Field(None, description="Joint limits (velocity, acceleration, jerk, position); each given one replaces the robot's.")
    task_limits: TaskLimits | None = None
    singular_threshold: PositiveNumber = Field(DEFAULT_SINGULAR_THRESHOLD, description="sigma_min(J) below this is reported singular.")
    samples: StrictInt | None = Field(None, ge=2, le=MAX_TASK_SAMPLES, description="Evenly spaced sample instants (default 101).")
    sample_period: PositiveNumber | None = Field(None, description="Sample every this many seconds instead.")
    time_scaling: Literal["report", "apply", "none"] | None = Field(
        None, description="Uniform scaling of the timing law to the limits: report (default with limits), apply, none."
    )

    @model_validator(mode="after")
    def _validate(self):
        space = self.task_space
        path, timing = self.path, self.timing
        if isinstance(path, LinePathModel):
            poses = [pose_value(space, path.start, "path.start"), pose_value(space, path.goal, "path.goal")]
            if timing.law == "spline":
                raise rule_error("timing", "timing.law 'spline' is for waypoints paths; a line takes quintic, cubic or linear")
            if timing.law == "linear":
                if (timing.duration is None) == (timing.speed is None):
                    raise rule_error("timing", "timing.law 'linear' needs duration or speed (linear or angular), one of them")
                if timing.speed is not None:
                    given = [k for k in ("path", "linear", "angular") if getattr(timing.speed, k) is not None]
                    if given != ["linear"] and given != ["angular"] or getattr(timing.speed, given[0]) == 0:
                        raise rule_error("timing", "timing.speed needs one non-zero linear (m/s) or angular (rad/s) speed")
                moved = {"start_speed", "end_speed", "start_path_acceleration", "end_path_acceleration"} & timing.model_fields_set
                if moved:
                    raise rule_error("timing", f"timing.law 'linear' has constant speed: {', '.join(sorted(moved))} do not apply")
            else:
                if timing.duration is None:
                    raise rule_error("timing", "timing.duration (s) is required for a line path (or law 'linear' with a speed)")
                if timing.speed is not None:
                    raise rule_error("timing", "timing.speed goes with law 'linear'; give duration and boundary speeds for the other laws")
                if timing.law == "cubic" and {"start_path_acceleration", "end_path_acceleration"} & timing.model_fields_set:
                    raise rule_error("timing", "timing.law 'cubic' has no boundary accelerations to set; use law 'quintic'")
            end = timing.start_time + (timing.duration or 0.0)
            if abs(timing.start_time) > CAPS.max_abs_value or abs(end) > CAPS.max_abs_value:
                raise rule_error("cap", f"timing: times beyond {CAPS.max_abs_value:g} s")
        else:
            if len(path.poses) != len(path.times):
                raise rule_error("count", f"path.poses has {len(path.poses)} entries but path.times has {len(path.times)}; one pose per time")
            check_times(path.times)
            poses = [pose_value(space, p, f"path.poses[{i}]") for i, p in enumerate(path.poses)]
            if timing.law not in (None, "spline"):
                raise rule_error("timing", f"a waypoints path is timed by its times: timing.law 'spline' (the default), not '{timing.law}'")
            extra = {"duration", "start_time", "speed", "start_path_acceleration", "end_path_acceleration"} & timing.model_fields_set
            if extra:
                raise rule_error("timing", f"a waypoints path carries its times: timing fields {', '.join(sorted(extra))} do not apply")
        if self.mapping == "pointwise" and self.joint_spline is not None:
            raise rule_error("joint_spline", "joint_spline options go with mapping 'joint_spline'")
        if self.joint_spline is not None:
            reserved = sorted(set(self.joint_spline.options) & set(RESERVED_JOINT_SPLINE_OPTIONS))
            if reserved:
                raise rule_error(
                    "joint_spline",
                    f"joint_spline.options may not set {', '.join(reserved)}: the task plan gives them (times and positions from the IK, "
                    "limits from limits and the robot, boundary velocities from the timing law)",
                )
        if self.samples is not None and self.sample_period is not None:
            raise rule_error("samples", "give samples or sample_period, not both")
        self.__pydantic_private__ = {"_poses": poses}
        return self

    @property
    def poses(self) -> list[PoseValue]:
        """The path's poses as PoseValue (start and goal, or the waypoints)."""
        return self.__pydantic_private__["_poses"]

    @property
    def dof(self) -> int:
        """For the sample-count caps: one value per task coordinate and joint is bounded elsewhere."""
        return 1
