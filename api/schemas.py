"""Response models of contract v1, declared for the docs, and the worked examples of the request body.

The request models are the library's (``planner.families.PlanProblem``). The response models here are
documentation: the routes serialize the library's dict with orjson (see ``api.responses``) and never
validate large numeric arrays through pydantic. Numbers are in the caller's units (the seeds use degrees
and seconds); ``[..dof]`` is one value per joint, joints numbered from 0.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

import planner
import problems
from planner.families import FamilyName
from planner.formats import csv_text
from planner.kinds import Kind
from planner.limits import POSITION, QUANTITIES

Quantity = Literal[QUANTITIES]
BoundedQuantity = Literal[(POSITION, *QUANTITIES)]


class Segment(BaseModel):
    start_time: float = Field(description="Segment start t_i (s).")
    end_time: float = Field(description="Segment end t_{i+1} (s).")
    degree: int = Field(description="Polynomial degree of the segment.")
    coefficients: list[list[float]] = Field(
        description="Per joint, ascending coefficients c0, c1, ... of c0 + c1 x + ..., x as `basis` says "
        "(local: t - t_i; normalized: (t - t_i)/(t_{i+1} - t_i); absolute: t)."
    )


class Knots(BaseModel):
    time: list[float] = Field(description="Knot times (the breaks), s.")
    position: list[list[float]] = Field(description="Position at each knot, [..dof] per knot.")
    velocity: list[list[float]] = Field(description="Velocity at each knot (units/s).")
    acceleration: list[list[float]] = Field(description="Acceleration at each knot (units/s^2).")


class Peak(BaseModel):
    joint: int = Field(description="Joint index.")
    value: float = Field(description="Signed value at the maximum of |quantity| (exact, from derivative roots).")
    time: float = Field(description="Instant of that maximum (s).")


class Peaks(BaseModel):
    velocity: list[Peak] = Field(description="One entry per joint.")
    acceleration: list[Peak] = Field(description="One entry per joint.")
    jerk: list[Peak] = Field(description="One entry per joint.")


class PositionExtreme(BaseModel):
    joint: int = Field(description="Joint index.")
    min: float = Field(description="Exact minimum position over the motion (from the roots of the velocity and the segment ends).")
    min_time: float = Field(description="Instant of the minimum (s).")
    max: float = Field(description="Exact maximum position.")
    max_time: float = Field(description="Instant of the maximum (s).")


class Violation(BaseModel):
    joint: int
    quantity: BoundedQuantity
    peak: float = Field(
        description="Signed exact peak; for position, the exact extreme beyond its bound (the minimum below min, the maximum above max)."
    )
    limit: float = Field(description="The limit it exceeds; for position, the bound it leaves (min or max).")
    time: float = Field(description="Instant of the peak (s).")


class LimitsCheck(BaseModel):
    satisfied: bool = Field(description="True when every exact peak is within its limit and every position within its bounds.")
    violations: list[Violation]
    sources: dict[BoundedQuantity, Literal["body", "robot"]] | None = Field(
        None, description="With a `robot` only: where each limit that applies comes from (the body's `limits`, or the robot's)."
    )


class Binding(BaseModel):
    joint: int = Field(description="Joint whose limit sets the factor.")
    quantity: Quantity
    time: float = Field(description="Instant of the binding peak in the unscaled trajectory (s).")
    scaled_time: float = Field(description="The same instant in the scaled trajectory (s).")


class TimeScaling(BaseModel):
    factor: float = Field(description="New duration / old duration of the minimal uniform time scaling.")
    duration: float = Field(description="Duration of the scaled trajectory (s).")
    binding: Binding | None = Field(description="What binds the factor; null when the motion is stationary.")
    applied: bool = Field(description="True when the returned trajectory is the scaled one (time_scaling 'apply').")
    notes: list[str] = Field(
        description="Side effects, e.g. non-zero boundary velocities divided by the factor, and each position outside its bounds: "
        "uniform scaling cannot fix it."
    )


class ColumnSamples(BaseModel):
    """profile_format 'columns' (default)."""

    time: list[float] = Field(description="Sample instants (s).")
    position: list[list[float]] = Field(description="[..dof] per sample.")
    velocity: list[list[float]]
    acceleration: list[list[float]]
    jerk: list[list[float]]


class RosTime(BaseModel):
    """builtin_interfaces/msg/Duration: the time from the start, rounded to the nanosecond."""

    sec: int = Field(description="Whole seconds.")
    nanosec: int = Field(description="Nanoseconds, 0 <= nanosec < 1e9.")


class RosPoint(BaseModel):
    positions: list[float]
    velocities: list[float]
    accelerations: list[float]
    time_from_start: RosTime = Field(description="From the trajectory start, as builtin_interfaces/Duration.")


class RosSamples(BaseModel):
    """profile_format 'ros2' (or 'ros', the same JSON): trajectory_msgs/msg/JointTrajectory."""

    joint_names: list[str]
    points: list[RosPoint]


class DurationRounding(BaseModel):
    """duration_rounding 'up_to_period': the uniform stretch to a whole number of sample periods."""

    factor: float = Field(description="New duration / old duration (>= 1; 1 when the duration already was a whole number of periods).")
    duration: float = Field(description="The rounded duration, periods x period (s).")
    period: float = Field(description="The sample period (s).")
    periods: int = Field(description="The whole number of periods: every sample step is exactly one period.")
    unrounded_duration: float = Field(description="The duration before rounding (after time_scaling 'apply', if given) (s).")
    notes: list[str] = Field(description="Side effects: non-zero boundary velocities and accelerations are divided by factor and factor^2.")


class SolverInfo(BaseModel):
    backend: str = Field(description="Numerical path taken, e.g. 'dense-lu', 'sparse-lu+reduced-kkt', 'qpoases'.")
    solve_time_s: float = Field(description="Wall time of the solve (s).")


class SingularEvent(BaseModel):
    start_time: float = Field(description="First sample instant of the run below the threshold (s).")
    end_time: float = Field(description="Last sample instant of the run (s).")
    minimum: float = Field(description="Smallest sigma_min(J) in the run.")
    time: float = Field(description="Its instant (s).")


class SingularityReport(BaseModel):
    sigma_min: float = Field(description="Smallest singular value of the task Jacobian along the motion (refined between samples).")
    time: float = Field(description="Its instant (s).")
    threshold: float = Field(description="sigma_min below this is reported singular.")
    refined: bool = Field(description="True when the minimum was located between the samples.")
    events: list[SingularEvent] = Field(description="Runs of instants where sigma_min < threshold.")
    samples: list[float] = Field(description="sigma_min(J) at each sample instant.")


class TaskSpace(BaseModel):
    """The task path of a joint plan by forward kinematics (bodies with a robot only)."""

    task: Literal["planar", "planar_position", "position", "pose"] = Field(
        description="planar (x, y, phi) for a planar robot of 3+ joints, planar_position (x, y) for a planar 2-joint robot, else pose."
    )
    time: list[float] = Field(description="The sample instants (s), as in samples.")
    position: list[list[float]] = Field(description="Tip position x, y, z per sample (m).")
    angle: list[float] | None = Field(None, description="planar: the tip angle phi about the base z axis per sample (rad, unwrapped).")
    orientation: list[list[float]] | None = Field(None, description="pose: the tip orientation per sample as a unit quaternion.")
    orientation_format: str | None = Field(None, description="pose: the quaternion's component order.")
    velocity: list[list[float]] = Field(description="J(q) q' per sample: the task rows of the tip twist (m/s, rad/s).")
    singularity: SingularityReport


class PlanResponse(BaseModel):
    """Contract v1 of POST /v1/plan: exactly what ``planner.plan(body)`` returns."""

    method: FamilyName
    dof: int = Field(description="Number of joints.")
    duration: float = Field(description="t_f - t_0 (s).")
    breaks: list[float] = Field(description="t_0 < ... < t_m (s).")
    basis: Literal["local", "normalized", "absolute"]
    segments: list[Segment]
    knots: Knots
    peaks: Peaks
    position_extremes: list[PositionExtreme] | None = Field(
        None,
        description="With position limits (the body's or the robot's) only: one entry per joint, the exact position extremes and their instants.",
    )
    limits_check: LimitsCheck | None = Field(description="null when no limits are given (nor by the robot).")
    time_scaling: TimeScaling | None = Field(
        description="null without velocity, acceleration or jerk limits (position bounds alone: scaling does not change positions) "
        "or with time_scaling 'none'."
    )
    duration_rounding: DurationRounding | None = Field(
        None,
        description="With duration_rounding 'up_to_period' only. The returned motion is the stretched one: a reported time_scaling is "
        "restated for it (factor divided by the stretch), an applied one is the scaling before the stretch.",
    )
    samples: ColumnSamples | RosSamples = Field(
        description="The first and last samples (and knots) hold the body's boundary values exactly; profile_format 'ros2'/'ros': points."
    )
    solver: SolverInfo
    task_space: TaskSpace | None = Field(None, description="With a robot only: the task path by forward kinematics and its singularities.")


class ErrorItem(BaseModel):
    loc: list[str | int] = Field(description="Where: ['body', <method>, <field>, ...]; for solver errors the field that causes it, e.g. ['limits'].")
    msg: str = Field(description="The field and the rule it breaks and how to fix it, or the solver's reason.")
    type: str = Field(
        description="Machine-readable kind, e.g. 'finite_number', 'times_order', 'infeasible', 'body_too_large'; "
        "'more_errors' for the last entry when more errors were found than are listed."
    )
    input: Any = Field(
        None,
        description="The offending input when it is small: non-finite numbers as strings, long strings cut with a note "
        "of their length, lone surrogates as their escape text.",
    )
    ctx: dict[str, Any] | None = None
    solver_status: str | None = Field(None, description="For solver errors: the solver's own status text, kept verbatim.")


class ErrorResponse(BaseModel):
    """Every error answer (4xx, 5xx): at most 64 KiB, at most 20 entries and a count of the rest."""

    detail: list[ErrorItem]


# --- worked examples (the seed problems), shown and runnable in /docs ---


SEED_SPLINE = problems.body("min-time-seed-001")
SEED_FOUR_THREE_FOUR = problems.body("seed-000-four-three-four")
SEED_QUINTIC = problems.body("min-time-seed-003")
SEED_TIMING_LAW = problems.body("seed-002-timing-law", drop=("samples",))
SEED_VIA_POINTS = problems.body("seed-004-pr-via-point", drop=("basis", "joint_names"))
ROS_PROFILE = {
    "method": "quintic",
    "times": [0, 1],
    "start": {"position": [0, 0]},
    "goal": {"position": [1, -1]},
    "samples": 5,
    "profile_format": "ros",
    "joint_names": ["shoulder", "elbow"],
}
PLAN_EXAMPLES: dict[str, dict] = {
    "seed_001_cubic_spline": {
        "summary": "Seed 001: cubic spline through 4 knots, V=250, A=1000",
        "description": "Clamped cubic spline (degrees). Peak velocity -308.1115 at t=2.2722 exceeds 250: "
        "minimal uniform time-scaling factor 1.2324, scaled duration 3.6973 s.",
        "value": SEED_SPLINE,
    },
    "seed_000_four_three_four": {
        "summary": "Seed 000: 4-3-4 pick-and-place, absolute-time coefficients",
        "description": "Travel segment q(t) = 90 - 127.5 t + 56.25 t^2 - 6.25 t^3; knot velocities 22.5 at t=2 and t=4.",
        "value": SEED_FOUR_THREE_FOUR,
    },
    "seed_003_quintic_two_joints": {
        "summary": "Seed 003: quintic rest-to-rest, 2-joint RP robot with per-joint bounds",
        "description": "Peak velocities -84.375 (joint 0) and 1.25 (joint 1); minimal scaled duration 2.4028 s, bound by joint 1 acceleration.",
        "value": SEED_QUINTIC,
    },
    "seed_002_timing_law": {
        "summary": "Seed 002: quintic timing law s(tau), state-to-rest",
        "description": "Start speed 0.5: normalized coefficients [0, 1, 0, 4, -7, 3].",
        "value": SEED_TIMING_LAW,
    },
    "seed_004_via_points": {
        "summary": "Seed 004: via-point cubic spline for a PR robot",
        "description": "No stop at the via point: knot velocity at t=2 is [1.125, 0].",
        "value": SEED_VIA_POINTS,
    },
    "ros_profile": {
        "summary": "ROS JointTrajectory-style samples with joint names",
        "description": "profile_format 'ros': points with positions/velocities/accelerations/time_from_start.",
        "value": ROS_PROFILE,
    },
}

CSV_EXAMPLE = csv_text(planner.plan({**ROS_PROFILE, "profile_format": "columns"})["samples"], ROS_PROFILE["joint_names"])
"""The CSV answer to the ROS example's body with column samples (5 samples), shown in the docs."""

MIN_TIME_EXAMPLES = {
    "seed_001_cubic_spline": {
        "summary": "Seed 001 spline, V = 250, A = 1000",
        "description": "Uniform scaling 3.6973 s; TOPP-RA 2.2396 s certified (its own 2.2394 s at 1000 gridpoints is 0.0066 % over "
        "the velocity limit between grid points; exact along-path optimum 2.2304 s); Ruckig per segment 2.139 s (leaves the path); "
        "optimized durations about 2.15 s.",
        "value": SEED_SPLINE,
    },
    "seed_003_quintic_two_joints": {
        "summary": "Seed 003 RP quintic, per-joint bounds",
        "description": "Uniform scaling 2.4028 s; straight joint-line optimum 2.0139 s; TOPP-RA 2.0383 s certified (its own 2.0176 s "
        "is 2.06 % over the acceleration limit at the end); Ruckig state-to-state 2.0111 s.",
        "value": SEED_QUINTIC,
    },
    "seed_001_toppra_500_with_samples": {
        "summary": "Seed 001, TOPP-RA only at 500 gridpoints, with sampled profiles",
        "value": {**SEED_SPLINE, "methods": ["uniform_scaling", "toppra"], "toppra": {"gridpoints": 500}, "include_samples": True, "samples": 21},
    },
}

PLAN_FIELDS = ["duration", "time_scaling", "limits_check", "peaks"]
BATCH_EXAMPLES = {
    "plan_seed_and_an_invalid_item": {
        "summary": "Seed 001 spline and one invalid body, summaries only",
        "description": "Item `seed-001` is planned (duration 3 s; time_scaling factor 1.2324 under its velocity limit); item "
        "`too-few-positions` has 3 times and 2 positions, so it is an error item naming `positions`; the batch is 200.",
        "value": {
            "kind": str(Kind.PLAN),
            "items": [
                {"id": "seed-001", **SEED_SPLINE},
                {"id": "too-few-positions", "method": SEED_SPLINE["method"], "times": [0, 1, 2], "positions": [0, 1]},
            ],
            "fields": PLAN_FIELDS,
        },
    },
    "min_time_seed": {
        "summary": "Seed 001, minimum time by uniform scaling and TOPP-RA",
        "value": {
            "kind": str(Kind.MIN_TIME),
            "items": [{"id": "seed-001", **SEED_SPLINE, "methods": ["uniform_scaling", "toppra"]}],
            "fields": ["planned_duration", "fastest", "fastest_same_path", "methods"],
        },
    },
}
