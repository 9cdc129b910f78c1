"""GET /v1/robots and /v1/robots/{name}: the robot catalogue (``planner.robots``, one data file per robot).

Descriptions are computed once per robot (a catalogue robot is shared by the process; its Pinocchio workspace is
used under a lock) and never hold null, NaN or infinity: an absent limit is left out.
"""

from __future__ import annotations

import functools
import threading
from typing import Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

from api.schemas import ErrorResponse
from planner.robots import CATALOGUE
from planner.robots.catalogue import catalogue_description, catalogue_summaries

router = APIRouter(prefix="/v1", tags=["robots"])
_LOCK = threading.Lock()

JointType = Literal["revolute", "prismatic"]
Matrix4 = list[list[float]]


class RobotSummary(BaseModel):
    name: str = Field(description="Catalogue name: use it as `robot` in a request, or GET /v1/robots/{name}.")
    title: str
    source: str = Field(description="Where the robot's numbers come from (a seed exercise, a maker's documentation).")
    dof: int = Field(description="Number of joints.")
    joint_types: list[JointType] = Field(description="Per joint, base to tip.")
    convention: Literal["standard", "modified"] = Field(description="DH convention of its table: standard, or modified (Craig).")
    closed_form: bool = Field(description="Whether closed-form inverse kinematics seeds the numeric one (the seeds' planar robots).")


class JointRange(BaseModel):
    min: float | None = Field(None, description="Lower bound of q (rad or m); absent when unbounded below.")
    max: float | None = Field(None, description="Upper bound of q (rad or m); absent when unbounded above.")


class JointLimits(BaseModel):
    name: str
    type: JointType
    position: JointRange | None = Field(None, description="Joint range; absent when unbounded on both sides.")
    velocity: float | None = Field(None, description="Max |q'| (rad/s or m/s); absent when not given.")
    acceleration: float | None = Field(None, description="Max |q''| (rad/s^2 or m/s^2); absent when not given.")
    jerk: float | None = Field(None, description="Max |q'''| (rad/s^3 or m/s^3); absent when not given.")


class DHGeometryRow(BaseModel):
    name: str | None = None
    type: JointType
    a: float = Field(description="Link length a [m] (modified: a_{i-1}).")
    alpha: float = Field(description="Link twist alpha [rad] (modified: alpha_{i-1}).")
    d: float | None = Field(None, description="Constant link offset d [m] of a revolute row.")
    theta: float | None = Field(None, description="Constant joint angle theta [rad] of a prismatic row.")
    offset: float = Field(description="Added to q in the joint variable: theta = q + offset (revolute), d = q + offset (prismatic).")


class DHGeometry(BaseModel):
    convention: Literal["standard", "modified"]
    joints: list[DHGeometryRow]


class RobotFrame(BaseModel):
    name: str
    type: str = Field(description="Pinocchio's frame type: operational, joint, body or fixed_joint.")
    parent_joint: str = Field(description="The joint that moves the frame ('universe': fixed to the base).")
    pose: Matrix4 = Field(description="Pose in the world frame at `tip_pose_at_zero.q` (4x4 rows, metres).")


class ConfigurationPose(BaseModel):
    q: list[float] = Field(description="Configuration (q = 0, clipped into the joint ranges).")
    pose: Matrix4 = Field(description="Tip pose at q (4x4 homogeneous, rows, metres).")


class RobotDetail(BaseModel):
    name: str
    title: str
    source: str
    sources: dict[str, str] = Field(description="Field -> where its numbers come from.")
    dof: int
    joint_names: list[str]
    joint_types: list[JointType]
    joints: list[JointLimits] = Field(description="Limits per joint; absent limits are left out.")
    planar: bool = Field(description="Moves in its base xy plane (the planar tasks x, y, phi apply).")
    tasks: list[str] = Field(description="Task spaces it supports (planar, planar_position, position, pose).")
    tip_frame: str
    tip_pose_at_zero: ConfigurationPose
    frames: list[RobotFrame] = Field(description="The model's frames: base DH frame dh_frame_0, per joint its joint frame and DH frame, the tip.")
    closed_form: bool
    units: str
    dh: DHGeometry = Field(description="The DH table (geometry; limits are in `joints`).")
    base: Matrix4 = Field(description="Pose of DH frame 0 in the world frame (4x4 rows).")
    tool: Matrix4 = Field(description="Pose of the tip frame in the last DH frame (4x4 rows).")


@functools.cache
def _detail(name: str) -> dict:
    with _LOCK:  # the catalogue robot's Pinocchio workspace is shared by the process
        return catalogue_description(name)


@router.get("/robots", response_model=list[RobotSummary], summary="List the robot catalogue")
def list_robots() -> list[dict]:
    """The catalogue robots (the seeds' planar robots, Franka Panda, UR5e), sorted by name."""
    return catalogue_summaries()


@router.get(
    "/robots/{name}",
    response_model=RobotDetail,
    response_model_exclude_unset=True,
    summary="One catalogue robot: DH table, limits, frames",
    responses={404: {"model": ErrorResponse, "description": "No catalogue robot of that name; the message lists the names."}},
)
def get_robot(name: str) -> dict:
    """The robot's DH table, joint limits (with their sources), frames and its tip pose at q = 0."""
    if name not in CATALOGUE:
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise HTTPException(
            status_code=404,
            detail=[
                {
                    "loc": ["path", "name"],
                    "msg": f"no robot named {shown!r} in the catalogue; its robots are {', '.join(CATALOGUE)} (GET /v1/robots)",
                    "type": "not_found",
                }
            ],
        )
    return _detail(name)
