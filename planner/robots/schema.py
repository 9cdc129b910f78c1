"""The JSON forms of a robot, validated by pydantic: a DH table, a URDF string, or a catalogue name.

    "panda"                                              a catalogue name (``planner.robots.CATALOGUE``)
    {"name": "panda"}                                    the same
    {"dh": {"convention": "standard", "joints": [...]}, "base": pose, "tool": pose}
    {"urdf": "<robot ...>", "tip": "frame name"}

A DH row is ``{"type": "revolute"|"prismatic", "a", "alpha", "d", "theta", "offset", "position": [min, max],
"velocity", "acceleration", "jerk"}``: lengths in metres, angles in radians, limits in rad or m per s^r. The
joint variable q is theta = q + offset (revolute) or d = q + offset (prismatic), so a revolute row gives its
constant ``d`` and a prismatic row its constant ``theta``; the variable's own field may be left out (or 0).
Conventions: ``standard`` (Denavit-Hartenberg, as in Siciliano et al.): A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha);
``modified`` (Craig, as in Franka's documentation): A_i = Rx(alpha) Tx(a) Rz(theta) Tz(d), row i carrying
alpha_{i-1} and a_{i-1}.

A pose (``base``: the robot's base in the world frame; ``tool``: the tip frame on the last DH frame) is a 4x4
homogeneous matrix (rows), or ``{"position": [x, y, z], "rpy": [roll, pitch, yaw]}`` (URDF's fixed-axis
X-Y-Z angles, radians), or ``{"position", "quaternion": [x, y, z, w]}`` (normalized within
``QUATERNION_TOLERANCE``, refused beyond), or ``{"position", "rotation" | "matrix": 3x3 rows}``, or ``{"position",
"euler": [a1, a2, a3], "sequence": "ZYX", "degrees"?}``: the words of a task path's poses (``planner.robots.orientation``).

Every rule broken is an ``InvalidProblem`` naming the field, the rule and the fix (``parse_robot_spec``).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AllowInfNan, BaseModel, ConfigDict, Discriminator, Field, Strict, Tag, TypeAdapter, ValidationError, model_validator

from ..caps import CAPS
from ..errors import InvalidProblem
from ..messages import bounded_text, shown_value
from ..types import Number, rule_error
from .orientation import ORIENTATION_WORDS, QUATERNION_TOLERANCE, euler_sequence_error, from_euler, unit_quaternion

MAX_URDF_CHARS = CAPS.max_urdf_chars
"""Largest URDF string accepted, in characters (``PLANNER_MAX_URDF_CHARS``)."""
MAX_ROBOT_JOINTS = CAPS.max_joints
"""Largest number of DH rows (and of URDF joints kept): the planner's joint cap (``PLANNER_MAX_JOINTS``)."""
ROTATION_TOLERANCE = 1e-9
"""A given rotation matrix must be orthonormal (and right-handed) to this accuracy."""


_URDF_DEFERRED: contextvars.ContextVar[bool] = contextvars.ContextVar("planner_urdf_builds_deferred", default=False)


@contextlib.contextmanager
def urdf_builds_deferred() -> Iterator[None]:
    """Within this context (and the threads started from it, which copy ``contextvars``), a URDF robot is never built:
    a request model validates its spec's shape and size only and leaves the robot pending (``Problem.robot_pending``:
    the joint count, the robot's limits and every rule that reads them are checked where the body is validated again,
    in a solver worker), and ``planner.robots.robot_from_spec`` refuses it. The HTTP server serves every request in
    it: untrusted model text reaches Pinocchio's native parser in a solver worker only, never in the server process."""
    token = _URDF_DEFERRED.set(True)
    try:
        yield
    finally:
        _URDF_DEFERRED.reset(token)


def urdf_deferred() -> bool:
    """True where URDF builds are deferred (``urdf_builds_deferred``)."""
    return _URDF_DEFERRED.get()


PositiveLimit = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=CAPS.max_abs_value)]
Vector3 = Annotated[list[Number], Field(min_length=3, max_length=3)]
Vector4 = Annotated[list[Number], Field(min_length=4, max_length=4)]
Matrix3 = Annotated[list[Vector3], Field(min_length=3, max_length=3)]
Matrix4 = Annotated[list[Vector4], Field(min_length=4, max_length=4)]


class PoseParts(BaseModel):
    """A pose as position + one orientation form (the words of a task path's poses, ``planner.robots.orientation``:
    rpy, quaternion, rotation or matrix, euler with sequence); all default to identity."""

    model_config = ConfigDict(extra="forbid")
    position: Vector3 = Field([0.0, 0.0, 0.0], description="[x, y, z] in metres.")
    rpy: Vector3 | None = Field(None, description="[roll, pitch, yaw] in radians: URDF's fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll) (euler 'xyz').")
    quaternion: Vector4 | None = Field(
        None, description=f"[x, y, z, w], scalar last; normalized if its norm is within {QUATERNION_TOLERANCE:g} of 1, refused beyond."
    )
    rotation: Matrix3 | None = Field(None, description="A 3x3 rotation matrix (rows), orthonormal, determinant +1.")
    matrix: Matrix3 | None = Field(None, description="The same as rotation (the word of a task path's poses).")
    euler: Vector3 | None = Field(None, description="Euler angles [a1, a2, a3] about sequence (radians unless degrees).")
    sequence: str | None = Field(
        None, max_length=3, description="Euler axes: upper case intrinsic (moving axes, 'ZYX'), lower case extrinsic (fixed axes, 'xyz' = rpy)."
    )
    degrees: Annotated[bool, Strict()] | None = Field(None, description="Euler angles in degrees (default radians).")

    @model_validator(mode="after")
    def _one_orientation(self):
        given = [name for name in ORIENTATION_WORDS if getattr(self, name) is not None]
        if len(given) > 1:
            raise rule_error("pose_orientation", f"give one orientation ({' or '.join(given)}), not {len(given)}")
        if self.euler is None and (self.sequence is not None or self.degrees is not None):
            raise rule_error("pose_orientation", "sequence and degrees go with euler angles only")
        if self.quaternion is not None:
            try:
                unit_quaternion(self.quaternion)
            except ValueError as error:
                raise rule_error("pose_quaternion", str(error)) from None
        for name in ("rotation", "matrix"):
            if getattr(self, name) is not None:
                _check_rotation(np.array(getattr(self, name), dtype=float), name)
        if self.euler is not None:
            error = "euler angles need their axis sequence, e.g. 'ZYX' (intrinsic) or 'xyz' (extrinsic)" if self.sequence is None else None
            error = error or euler_sequence_error(self.sequence)
            if error:
                raise rule_error("euler_sequence", error)
        return self


def _check_rotation(rotation: np.ndarray, field: str) -> None:
    error = float(np.abs(rotation @ rotation.T - np.eye(3)).max())
    if error > ROTATION_TOLERANCE or np.linalg.det(rotation) < 0:
        raise rule_error(
            "pose_rotation",
            f"{field} must be a rotation matrix (orthonormal to {ROTATION_TOLERANCE:g}, determinant +1); |R R^T - I| = {error:.3g}, "
            f"det = {np.linalg.det(rotation):.6g}",
        )


def _pose_form(value: Any) -> str:
    return "matrix" if isinstance(value, list) else "parts"


Pose = Annotated[
    Annotated[Matrix4, Tag("matrix")] | Annotated[PoseParts, Tag("parts")],
    Discriminator(_pose_form),
    Field(description="A 4x4 homogeneous matrix (rows), or {position, rpy | quaternion | rotation | matrix | euler with sequence}."),
]


def pose_matrix(pose: Any) -> np.ndarray:
    """A validated ``Pose`` (or None: identity) as a (4, 4) homogeneous matrix."""
    import pinocchio as pin

    if pose is None:
        return np.eye(4)
    if isinstance(pose, list):
        return np.array(pose, dtype=float)
    matrix = np.eye(4)
    matrix[:3, 3] = pose.position
    if pose.rpy is not None:
        matrix[:3, :3] = pin.rpy.rpyToMatrix(*pose.rpy)
    elif pose.quaternion is not None:
        x, y, z, w = unit_quaternion(pose.quaternion)
        matrix[:3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    elif pose.rotation is not None or pose.matrix is not None:
        matrix[:3, :3] = pose.rotation if pose.rotation is not None else pose.matrix
    elif pose.euler is not None:
        matrix[:3, :3] = from_euler(pose.euler, pose.sequence, bool(pose.degrees))
    return matrix


def _check_matrix_pose(pose: Any, field: str) -> None:
    if isinstance(pose, list):
        matrix = np.array(pose, dtype=float)
        if np.abs(matrix[3] - [0, 0, 0, 1]).max() > 0:
            raise rule_error("pose_matrix", f"{field}: the last row of a homogeneous matrix must be [0, 0, 0, 1], got {matrix[3].tolist()}")
        _check_rotation(matrix[:3, :3], f"{field} (its upper-left 3x3 block)")


PositionRange = Annotated[
    list[Number | None],
    Field(min_length=2, max_length=2, description="[min, max] joint position (rad or m), min < max; null for an unbounded side."),
]


class DHJoint(BaseModel):
    """One DH row. Lengths in metres, angles in radians; limits in rad (or m) per s^r."""

    model_config = ConfigDict(extra="forbid")
    type: Literal["revolute", "prismatic"] = Field(description="revolute: theta = q + offset; prismatic: d = q + offset.")
    name: str | None = Field(None, max_length=80, description="Joint name (default joint_<i>, from 1).")
    a: Number = Field(0.0, description="Link length a [m] (modified: a_{i-1}).")
    alpha: Number = Field(0.0, description="Link twist alpha [rad] (modified: alpha_{i-1}).")
    d: Number | None = Field(None, description="Link offset d [m]: a constant of a revolute row (the variable of a prismatic one).")
    theta: Number | None = Field(None, description="Joint angle theta [rad]: a constant of a prismatic row (the variable of a revolute one).")
    offset: Number = Field(0.0, description="Added to q in the joint variable (rad or m): theta = q + offset or d = q + offset.")
    position: PositionRange | None = Field(None, description="[min, max] of q (rad or m); unbounded if absent.")
    velocity: PositiveLimit | None = Field(None, description="Max |q'| (rad/s or m/s).")
    acceleration: PositiveLimit | None = Field(None, description="Max |q''| (rad/s^2 or m/s^2).")
    jerk: PositiveLimit | None = Field(None, description="Max |q'''| (rad/s^3 or m/s^3).")

    @model_validator(mode="after")
    def _variable_and_range(self):
        variable = "theta" if self.type == "revolute" else "d"
        value = getattr(self, variable)
        if value not in (None, 0.0):
            raise rule_error(
                "dh_variable",
                f"a {self.type} row's {variable} is its joint variable ({variable} = q + offset): give its constant part as offset "
                f"(offset = {value!r}), and leave {variable} out",
            )
        if self.position is not None and None not in self.position and not self.position[0] < self.position[1]:
            raise rule_error("position_order", f"position = {self.position}: min must be below max; give [min, max] with min < max")
        return self

    @property
    def constant_theta(self) -> float:
        return self.offset if self.type == "revolute" else float(self.theta or 0.0)

    @property
    def constant_d(self) -> float:
        return float(self.d or 0.0) if self.type == "revolute" else self.offset


class DHTable(BaseModel):
    model_config = ConfigDict(extra="forbid")
    convention: Literal["standard", "modified"] = Field(
        "standard", description="standard: A = Rz(theta) Tz(d) Tx(a) Rx(alpha); modified (Craig): A = Rx(alpha) Tx(a) Rz(theta) Tz(d)."
    )
    joints: Annotated[list[DHJoint], Field(min_length=1, max_length=MAX_ROBOT_JOINTS)] = Field(description="One row per joint, base to tip.")


class DHRobotSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = Field(None, max_length=80, description="A name for the robot (default 'dh').")
    dh: DHTable
    base: Pose | None = Field(None, description="Pose of the DH frame 0 in the world (base) frame (default identity).")
    tool: Pose | None = Field(None, description="Pose of the tip (tool) frame in the last DH frame (default identity).")
    tip: str | None = Field(None, max_length=80, description="Name of the tip frame (default 'tool').")

    @model_validator(mode="after")
    def _poses(self):
        _check_matrix_pose(self.base, "base")
        _check_matrix_pose(self.tool, "tool")
        return self


class URDFRobotSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str | None = Field(None, max_length=80, description="A name for the robot (default: the URDF's robot name).")
    urdf: str = Field(min_length=1, max_length=MAX_URDF_CHARS, description="The URDF document (XML text).")
    tip: str = Field(min_length=1, max_length=200, description="The tip frame: a link or joint name of the URDF.")


class CatalogueRobotSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=80, description="A catalogue robot: GET /v1/robots lists them.")


def _robot_form(value: Any) -> str | None:
    if isinstance(value, str):
        return "catalogue_name"
    if isinstance(value, dict):
        if "dh" in value:
            return "dh"
        if "urdf" in value:
            return "urdf"
        if "name" in value:
            return "catalogue"
        return None
    if isinstance(value, BaseModel):
        return {DHRobotSpec: "dh", URDFRobotSpec: "urdf", CatalogueRobotSpec: "catalogue"}.get(type(value))
    return None


ROBOT_FORMS = (
    'a catalogue name ("panda"), {"name": ...}, {"dh": {"convention", "joints": [...]}, "tool"?: pose} or {"urdf": "<robot ...>", "tip": "frame"}'
)

RobotSpec = Annotated[
    Annotated[Annotated[str, Field(min_length=1, max_length=80)], Tag("catalogue_name")]
    | Annotated[CatalogueRobotSpec, Tag("catalogue")]
    | Annotated[DHRobotSpec, Tag("dh")]
    | Annotated[URDFRobotSpec, Tag("urdf")],
    Discriminator(_robot_form, custom_error_type="robot_form", custom_error_message=f"a robot is {ROBOT_FORMS}"),
    Field(description=f"The robot: {ROBOT_FORMS}."),
]
"""The annotation to embed a robot in another request model (``robot: RobotSpec``)."""

_ADAPTER = TypeAdapter(RobotSpec)
_TAGS = ("catalogue_name", "catalogue", "dh", "urdf")
_POSE_TAGS = ("matrix", "parts")
_ROW_FIELDS = ", ".join(DHJoint.model_fields)


def _field_loc(loc: tuple) -> tuple:
    """pydantic's loc without the union tags: the robot form's (first part) and a pose form's (after base / tool)."""
    parts = list(loc[1:] if loc and loc[0] in _TAGS else loc)
    return tuple(part for i, part in enumerate(parts) if not (part in _POSE_TAGS and i > 0 and parts[i - 1] in ("base", "tool")))


def _message(error: dict) -> str:
    loc = list(_field_loc(error["loc"]))
    field = str(loc[-1]) if loc else ""
    if error["type"] == "extra_forbidden":
        if "joints" in loc:
            return f"{bounded_text(field, 80)!r} is not a field of a DH row; its fields are {_ROW_FIELDS}"
        return f"{bounded_text(field, 80)!r} is not a field here; a robot is {ROBOT_FORMS}"
    if error["type"] == "literal_error" and field == "type":
        return f"type {shown_value(error.get('input'))} is not a joint type: give 'revolute' or 'prismatic'"
    if error["type"] == "literal_error" and field == "convention":
        return f"convention {shown_value(error.get('input'))} is not a DH convention: give 'standard' or 'modified' (Craig)"
    if error["type"] == "missing" and field == "type":
        return "every DH row needs a type: 'revolute' or 'prismatic'"
    return bounded_text(str(error["msg"]))


def spec_errors(error: ValidationError, prefix: tuple = ()) -> list[dict]:
    """pydantic's errors as [{"loc", "msg", "type"}] with the union tags left out of ``loc``."""
    entries = []
    for e in error.errors(include_url=False):
        loc = tuple(prefix) + _field_loc(e["loc"])
        entries.append({"loc": loc, "msg": _message(e), "type": e["type"]})
    return entries


def parse_robot_spec(spec: Any, *, loc: tuple = ("robot",)):
    """Validate one robot spec (str, dict or a validated model); raises InvalidProblem naming each broken field."""
    if isinstance(spec, (DHRobotSpec, URDFRobotSpec, CatalogueRobotSpec)):
        return spec
    try:
        return _ADAPTER.validate_python(spec)
    except ValidationError as error:
        errors = spec_errors(error, loc)
        summary = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors[:5])
        raise InvalidProblem(summary, errors=errors) from None
