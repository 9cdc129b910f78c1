"""``Robot``: a serial robot as a Pinocchio model with one tip frame; kinematics by Pinocchio, never by hand.

    robot = Robot.from_dh({"convention": "standard", "joints": [...]}, tool=None)   # or Robot.from_urdf(xml, tip)
    robot.forward(q)                   # (4, 4) pose of the tip in the base (world) frame
    robot.jacobian(q)                  # (6, dof): rows vx, vy, vz, wx, wy, wz of the tip, world-aligned (LOCAL_WORLD_ALIGNED)
    robot.jacobian_derivative(q, dq)   # (6, dof): dJ/dt along dq, so that the tip's (linear, angular) acceleration is J ddq + Jdot dq
    robot.task_value(q, "planar")      # (3,) x, y [m], phi [rad] (rotation about the base z axis)
    robot.task_jacobian(q, "planar")   # (3, dof): the rows vx, vy, wz of the Jacobian

Inverse kinematics takes a Robot (``planner.robots.ik``: ``inverse_kinematics(robot, target, "pose", q0)`` ->
IKResult(q, residual, iterations, converged), ``task_error(robot, q, target, task)``).

Tasks (``TASKS``): ``planar`` (x, y, phi) and ``planar_position`` (x, y) for robots that move in their base xy
plane; ``position`` (x, y, z); ``pose`` (position + orientation: a target is a (4, 4) matrix or a (7,) vector
x, y, z, qx, qy, qz, qw; the task velocity is the twist (v, w), world-aligned). Units: metres, radians, seconds.

A Robot holds one Pinocchio ``Data`` workspace: use one Robot per thread (the service runs requests in worker
processes).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InvalidProblem
from . import schema
from .jacobians import PLANAR_TASKS, TASKS, frame_jacobian, frame_jacobian_derivative
from .urdf import NO_LIMIT, WORLD_FRAME, inspect_urdf

PLANAR_TOLERANCE = 1e-9
"""A robot moves in its base xy plane if the z, wx, wy rows of its Jacobian (and the tip's tilt) stay below this."""
REVOLUTE_JOINTS = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
PRISMATIC_JOINTS = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


def _rx(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("x", angle), np.zeros(3))


def _rz(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", angle), np.zeros(3))


def _translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def _limit(value: float) -> float:
    """A Pinocchio bound: +-inf (its sign kept) from NO_LIMIT on (Pinocchio's own "no limit" is the largest double)."""
    return math.copysign(math.inf, value) if abs(value) >= NO_LIMIT else float(value)


def frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame ``name``: a link's body frame where a joint of the same name shares its pose (URDF), else the
    only frame of that name (Pinocchio's own lookup refuses a name two frames carry)."""
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    return model.getFrameId(name)


class Robot:
    """A serial robot: Pinocchio model, tip frame, joint limits.

    Attributes: name, dof, joint_names, joint_types ("revolute"/"prismatic"), position_limits ((dof, 2) [min, max],
    +-inf where absent), velocity_limits / acceleration_limits / jerk_limits ((dof,), inf where absent, or None
    if no joint has one), tip_frame (name), model (pin.Model), data (its pin.Data), planar (moves in the base xy
    plane), dh (the validated DH table, or None), source (where the numbers come from, or None)."""

    def __init__(
        self,
        model: pin.Model,
        tip_frame: str,
        *,
        name: str,
        position_limits: np.ndarray | None = None,
        velocity_limits: np.ndarray | None = None,
        acceleration_limits: np.ndarray | None = None,
        jerk_limits: np.ndarray | None = None,
        dh: schema.DHRobotSpec | None = None,
        source: str | None = None,
        closed_form: Callable | None = None,
    ):
        self.model = model
        self.data = model.createData()
        self.name = name
        self.tip_frame = tip_frame
        self.tip_id = frame_id(model, tip_frame)
        self.dof = model.nv
        self.joint_names = [str(n) for n in model.names[1:]]
        self.joint_types = [_joint_type(model.joints[j].shortname()) for j in range(1, model.njoints)]
        if position_limits is None:
            position_limits = np.column_stack([[_limit(v) for v in model.lowerPositionLimit], [_limit(v) for v in model.upperPositionLimit]])
        self.position_limits = np.asarray(position_limits, dtype=float).reshape(self.dof, 2)
        self.velocity_limits = velocity_limits
        self.acceleration_limits = acceleration_limits
        self.jerk_limits = jerk_limits
        self.dh = dh
        self.source = source
        self.closed_form = closed_form
        self._lower = self.position_limits[:, 0].copy()
        self._upper = self.position_limits[:, 1].copy()
        self._revolute = np.array([t == "revolute" for t in self.joint_types])
        self.planar = self._moves_in_plane()

    def with_position_limits(self, lower: np.ndarray, upper: np.ndarray) -> Robot:
        """A copy with position limits lower, upper (dof,) [rad or m, +-inf where absent]: the same Pinocchio model and
        other limits, its own ``data`` workspace."""
        limits = np.column_stack([np.asarray(lower, dtype=float).reshape(self.dof), np.asarray(upper, dtype=float).reshape(self.dof)])
        bounded = copy.copy(self)
        bounded.data = self.model.createData()
        bounded.position_limits = limits
        bounded._lower, bounded._upper = limits[:, 0].copy(), limits[:, 1].copy()
        return bounded

    # ---------- construction ----------

    @classmethod
    def from_dh(cls, table: Any, tool: Any = None, name: str | None = None, *, base: Any = None, tip: str | None = None) -> Robot:
        """A robot from a DH table ``{"convention": "standard"|"modified", "joints": [rows]}`` (see ``planner.robots.schema``).

        Each row becomes a fixed placement plus a revolute-z or prismatic-z Pinocchio joint; ``base`` places DH frame
        0 in the world, ``tool`` places the tip frame on the last DH frame (poses: 4x4 or {position, rpy|quaternion|rotation})."""
        if isinstance(table, schema.DHRobotSpec):
            spec = table
        else:
            body = {"dh": table.model_dump() if isinstance(table, schema.DHTable) else table}
            for key, value in (("tool", tool), ("base", base), ("name", name), ("tip", tip)):
                if value is not None:
                    body[key] = value.tolist() if isinstance(value, np.ndarray) else value
            spec = schema.parse_robot_spec(body)
        return cls._build_dh(spec)

    @classmethod
    def _build_dh(cls, spec: schema.DHRobotSpec, *, source: str | None = None, closed_form: Callable | None = None, name: str | None = None) -> Robot:
        model = pin.Model()
        model.name = name or spec.name or "dh"
        rows = spec.dh.joints
        names = [row.name or f"joint_{i + 1}" for i, row in enumerate(rows)]
        tip_name = spec.tip or "tool"
        dh_frames = [f"dh_frame_{i}" for i in range(len(rows) + 1)]
        if len(set(names)) != len(names):
            raise InvalidProblem("robot.dh.joints: joint names must be unique", loc=("robot", "dh", "joints"))
        if WORLD_FRAME in names:
            raise InvalidProblem(
                f"robot.dh.joints: joint name {WORLD_FRAME!r} is the world frame's name in the kinematics library: give the joint another name",
                loc=("robot", "dh", "joints"),
            )
        if tip_name == WORLD_FRAME:
            raise InvalidProblem(
                f"robot.tip {WORLD_FRAME!r} is the world frame's name, which no joint moves: name the tip frame otherwise (default 'tool'); "
                "tool places it on the last DH frame",
                loc=("robot", "tip"),
            )
        if tip_name in names or tip_name in dh_frames or set(names) & set(dh_frames):
            raise InvalidProblem(
                f"robot.tip {tip_name!r} or a joint name is taken: joint names, the tip and the DH frames ({dh_frames[0]} ...) must differ",
                loc=("robot", "tip"),
            )
        modified = spec.dh.convention == "modified"
        base = pin.SE3(schema.pose_matrix(spec.base))
        model.addFrame(pin.Frame(dh_frames[0], 0, base, pin.FrameType.OP_FRAME))
        placement = base  # of the next joint, in its parent joint's frame
        parent = 0
        inf = np.array([math.inf])
        for i, row in enumerate(rows):
            constant = _rz(row.constant_theta) * _translation(z=row.constant_d)
            link = _translation(x=row.a) * _rx(row.alpha)
            if modified:  # A_i = Rx(alpha) Tx(a) Rz(theta) Tz(d): the joint moves after the row's constant part
                placement = placement * _rx(row.alpha) * _translation(x=row.a) * constant
            joint = pin.JointModelRZ() if row.type == "revolute" else pin.JointModelPZ()
            lower, upper = row.position if row.position is not None else (None, None)
            parent = model.addJoint(
                parent,
                joint,
                placement,
                names[i],
                inf,
                np.array([row.velocity or math.inf]),
                np.array([-math.inf if lower is None else lower]),
                np.array([math.inf if upper is None else upper]),
            )
            model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
            model.addFrame(pin.Frame(names[i], parent, pin.SE3.Identity(), pin.FrameType.JOINT))
            # standard: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), the joint's motion first; the rest places the next joint
            placement = constant * link if not modified else pin.SE3.Identity()
            # DH frame i: standard, after the row's constants; modified (Craig), the joint's own frame
            model.addFrame(pin.Frame(dh_frames[i + 1], parent, placement, pin.FrameType.OP_FRAME))
        model.addFrame(pin.Frame(tip_name, parent, placement * pin.SE3(schema.pose_matrix(spec.tool)), pin.FrameType.OP_FRAME))
        dof = len(rows)
        bounds = [row.position or (None, None) for row in rows]
        position = np.array([[-math.inf if lower is None else lower, math.inf if upper is None else upper] for lower, upper in bounds]).reshape(
            dof, 2
        )
        return cls(
            model,
            tip_name,
            name=model.name,
            position_limits=position,
            velocity_limits=_limit_vector([row.velocity for row in rows]),
            acceleration_limits=_limit_vector([row.acceleration for row in rows]),
            jerk_limits=_limit_vector([row.jerk for row in rows]),
            dh=spec,
            source=source,
            closed_form=closed_form,
        )

    @classmethod
    def from_urdf(cls, urdf: str, tip: str, name: str | None = None) -> Robot:
        """A robot from a URDF document (XML text) and its tip frame (a link or joint name).

        The text is checked first (``planner.robots.urdf.inspect_urdf``: caps, tree, tip, axes, numbers; mimic joints on
        the way to the tip are refused) and Pinocchio reads only the document rebuilt from the checked values.
        Joints that do not move the tip (a gripper's fingers, another branch) are locked at their neutral value.
        Position and velocity limits come from the URDF's <limit> tags, bounds of magnitude >= 1e300 meaning none
        (URDF has no acceleration or jerk limits)."""
        spec = schema.parse_robot_spec({"urdf": urdf, "tip": tip, **({"name": name} if name else {})})
        return cls._build_urdf(spec)

    @classmethod
    def _build_urdf(cls, spec: schema.URDFRobotSpec) -> Robot:
        inspection = inspect_urdf(spec.urdf, spec.tip)  # refuses before Pinocchio: it reads only the document rebuilt from the checks
        try:
            full = pin.buildModelFromXML(inspection.pinocchio_urdf())
        except (ValueError, RuntimeError) as error:
            reason = " ".join(str(error).split())
            raise InvalidProblem(f"robot.urdf: not a URDF Pinocchio can read: {schema.bounded_text(reason, 300)}", loc=("robot", "urdf")) from None
        chain = {joint.name: joint for joint in inspection.chain}
        locked = [j for j in range(1, full.njoints) if full.names[j] not in chain]
        model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        model.name = spec.name or inspection.robot_name
        joints = [chain[str(name)] for name in model.names[1:]]
        position = np.array([[joint.lower, joint.upper] for joint in joints], dtype=float).reshape(len(joints), 2)
        velocity = [joint.velocity if joint.velocity is not None and 0 < joint.velocity < math.inf else None for joint in joints]
        return cls(model, spec.tip, name=model.name, position_limits=position, velocity_limits=_limit_vector(velocity))

    # ---------- checks ----------

    def configuration(self, q: Any, field: str = "q") -> np.ndarray:
        """q as a (dof,) float array; InvalidProblem if it has the wrong size or a non-finite entry."""
        try:
            array = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise InvalidProblem(f"{field} must be {self.dof} numbers (one per joint of {self.name})", loc=(field,)) from None
        if array.shape != (self.dof,):
            raise InvalidProblem(f"{field} has shape {array.shape} but {self.name} has {self.dof} joints: give {self.dof} numbers", loc=(field,))
        if not np.isfinite(array).all():
            j = int(np.flatnonzero(~np.isfinite(array))[0])
            raise InvalidProblem(f"{field}[{j}] = {float(array[j])}: joint values must be finite numbers", loc=(field, j))
        return array

    def _task(self, task: str) -> tuple[int, ...]:
        rows = TASKS.get(task)
        if rows is None:
            raise InvalidProblem(f"task {schema.shown_value(task)} is not a task: give one of {', '.join(TASKS)}", loc=("task",))
        if task in PLANAR_TASKS and not self.planar:
            raise InvalidProblem(
                f"task {task!r} needs a robot that moves in its base xy plane (tip z along base z); {self.name} does not: use 'position' or 'pose'",
                loc=("task",),
            )
        return rows

    def within_limits(self, q: np.ndarray, tolerance: float = 0.0) -> bool:
        return bool(np.all(q >= self._lower - tolerance) and np.all(q <= self._upper + tolerance))

    def _moves_in_plane(self) -> bool:
        rng = np.random.default_rng(0)
        for _ in range(3):
            q = self._random_configuration(rng)
            J = frame_jacobian(self.model, self.data, q, self.tip_id)
            rotation = pin.updateFramePlacement(self.model, self.data, self.tip_id).rotation
            if np.abs(J[2:5]).max() > PLANAR_TOLERANCE or abs(rotation[2, 2] - 1.0) > PLANAR_TOLERANCE:
                return False
        return True

    def _random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform within finite limits; +-pi (revolute) or +-1 m (prismatic) around the finite side otherwise."""
        span = np.where(self._revolute, math.pi, 1.0)
        lower = np.where(np.isfinite(self._lower), self._lower, np.where(np.isfinite(self._upper), self._upper - 2 * span, -span))
        upper = np.where(np.isfinite(self._upper), self._upper, lower + 2 * span)
        return rng.uniform(lower, upper)

    # ---------- kinematics (Pinocchio) ----------

    def placement(self, q: Any) -> pin.SE3:
        """The tip's pose as a pin.SE3 (a copy)."""
        q = self.configuration(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.SE3(pin.updateFramePlacement(self.model, self.data, self.tip_id))

    def forward(self, q: Any) -> np.ndarray:
        """(4, 4) homogeneous pose of the tip frame in the base (world) frame; metres."""
        return self.placement(q).homogeneous

    def jacobian(self, q: Any) -> np.ndarray:
        """(6, dof) tip Jacobian, world-aligned at the tip: rows vx, vy, vz [m/s], wx, wy, wz [rad/s] per unit joint rate."""
        q = self.configuration(q)
        return frame_jacobian(self.model, self.data, q, self.tip_id)

    def jacobian_derivative(self, q: Any, dq: Any) -> np.ndarray:
        """(6, dof) time derivative of ``jacobian`` along the joint velocity dq (Pinocchio's frame Jacobian time variation)."""
        q = self.configuration(q)
        dq = self.configuration(dq, "dq")
        return frame_jacobian_derivative(self.model, self.data, q, dq, self.tip_id)

    def task_value(self, q: Any, task: str = "pose", previous: Any = None) -> np.ndarray:
        """The task coordinates of the tip at q.

        planar: (x, y, phi), phi = atan2(R[1, 0], R[0, 0]), unwrapped to within pi of ``previous[2]`` when given;
        planar_position: (x, y); position: (x, y, z); pose: (x, y, z, qx, qy, qz, qw), the quaternion's sign
        chosen nearest ``previous[3:]`` when given (else qw >= 0)."""
        self._task(task)
        placement = self.placement(q)
        return self._value(placement, task, previous)

    def _value(self, placement: pin.SE3, task: str, previous: Any = None) -> np.ndarray:
        p = placement.translation
        if task == "position":
            return np.array(p)
        if task == "planar_position":
            return np.array(p[:2])
        if task == "planar":
            rotation = placement.rotation
            phi = math.atan2(rotation[1, 0], rotation[0, 0])
            if previous is not None:
                reference = float(np.asarray(previous, dtype=float)[2])
                phi += 2.0 * math.pi * round((reference - phi) / (2.0 * math.pi))
            return np.array([p[0], p[1], phi])
        value = np.array(pin.SE3ToXYZQUAT(placement))
        if previous is not None:
            if float(np.dot(value[3:], np.asarray(previous, dtype=float)[3:])) < 0:
                value[3:] *= -1
        elif value[6] < 0:
            value[3:] *= -1
        return value

    def task_jacobian(self, q: Any, task: str = "pose") -> np.ndarray:
        """(k, dof) rows of ``jacobian`` for the task (planar: vx, vy, wz; position: vx, vy, vz; pose: all 6)."""
        rows = self._task(task)
        return self.jacobian(q)[list(rows)]

    def task_jacobian_derivative(self, q: Any, dq: Any, task: str = "pose") -> np.ndarray:
        """(k, dof) rows of ``jacobian_derivative`` for the task."""
        rows = self._task(task)
        return self.jacobian_derivative(q, dq)[list(rows)]

    def singular_values(self, q: Any, task: str = "pose") -> np.ndarray:
        """Singular values of the task Jacobian at q, descending (min(k, dof) values; units mix m and rad)."""
        return np.linalg.svd(self.task_jacobian(q, task), compute_uv=False)

    # ---------- description ----------

    def frames(self, q: Any = None) -> list[dict]:
        """The model's frames (Pinocchio's, 'universe' left out): name, type, parent joint ('universe' for a fixed frame
        of the base) and, when q is given, the frame's pose at q ("pose": 4x4 rows, world frame)."""
        kinds = {
            pin.FrameType.OP_FRAME: "operational",
            pin.FrameType.JOINT: "joint",
            pin.FrameType.BODY: "body",
            pin.FrameType.FIXED_JOINT: "fixed_joint",
        }
        names = list(self.model.names)
        if q is not None:
            pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        frames = []
        for index, frame in enumerate(self.model.frames):
            if frame.name == "universe":
                continue
            entry = {"name": frame.name, "type": kinds.get(frame.type, str(frame.type)), "parent_joint": names[frame.parentJoint]}
            if q is not None:
                entry["pose"] = self.data.oMf[index].homogeneous.tolist()
            frames.append(entry)
        return frames

    def describe(self) -> dict:
        """JSON-ready description, free of null, NaN and infinity: an absent limit is left out.

        {name, dof, joint_names, joint_types, joints: [{name, type, position?: {min?, max?}, velocity?, acceleration?,
        jerk?}], planar, tasks, tip_frame, tip_pose_at_zero: {q, pose (4x4 rows)}, frames (with their poses at that q), closed_form, units} and, for
        a DH robot, dh: {convention, joints: geometry rows (type, name, a, alpha, d | theta, offset)}, base, tool (4x4)."""

        def limits(j: int) -> dict:
            entry: dict[str, Any] = {"name": self.joint_names[j], "type": self.joint_types[j]}
            lower, upper = self.position_limits[j]
            position = {key: float(value) for key, value in (("min", lower), ("max", upper)) if math.isfinite(value)}
            if position:
                entry["position"] = position
            for quantity, values in (("velocity", self.velocity_limits), ("acceleration", self.acceleration_limits), ("jerk", self.jerk_limits)):
                if values is not None and math.isfinite(values[j]):
                    entry[quantity] = float(values[j])
            return entry

        zero = np.clip(np.zeros(self.dof), self._lower, self._upper)
        description = {
            "name": self.name,
            "dof": self.dof,
            "joint_names": self.joint_names,
            "joint_types": self.joint_types,
            "joints": [limits(j) for j in range(self.dof)],
            "planar": self.planar,
            "tasks": [t for t in TASKS if self.planar or t not in PLANAR_TASKS],
            "tip_frame": self.tip_frame,
            "tip_pose_at_zero": {"q": zero.tolist(), "pose": self.forward(zero).tolist()},
            "frames": self.frames(zero),
            "closed_form": self.closed_form is not None,
            "units": "lengths in m, angles in rad, limits in rad (m) per s^r",
        }
        if self.dh is not None:
            geometry = {"name", "type", "a", "alpha", "d", "theta", "offset"}
            rows = [{key: value for key, value in row.model_dump(exclude_none=True).items() if key in geometry} for row in self.dh.dh.joints]
            description["dh"] = {"convention": self.dh.dh.convention, "joints": rows}
            description["base"] = schema.pose_matrix(self.dh.base).tolist()
            description["tool"] = schema.pose_matrix(self.dh.tool).tolist()
        return description

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, joints={''.join('R' if t == 'revolute' else 'P' for t in self.joint_types)}, tip={self.tip_frame!r})"


def _joint_type(shortname: str) -> str:
    if shortname in REVOLUTE_JOINTS:
        return "revolute"
    if shortname in PRISMATIC_JOINTS:
        return "prismatic"
    return shortname


def _limit_vector(values: list[float | None]) -> np.ndarray | None:
    """(dof,) limits with inf where absent, or None when no joint has one."""
    if all(v is None for v in values):
        return None
    return np.array([math.inf if v is None else float(v) for v in values])
