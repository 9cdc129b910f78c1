"""The figure of a task plan: the tip's path with the robot drawn at a few instants, the joints, sigma_min(J).

``task_plan_figure(body, fmt)`` -> PNG or SVG bytes. Left: the task path (target dashed, achieved solid) in the
base xy plane for a planar robot (as seed 002 Fig. 10 and seed 003 Fig. 9), in 3-D for the others, with the robot's
joint origins and tip joined by links at ``ROBOT_INSTANTS`` instants (light to dark in time) and singular instants
marked; right: joint position, velocity and acceleration against time (limits dashed) and sigma_min(J) with its
threshold. matplotlib is imported inside the functions (Agg canvas, no pyplot state).
"""

from __future__ import annotations

import numpy as np

from ..plot import _render
from .plan import TaskPlan, task_plan

ROBOT_INSTANTS = 5
"""The robot is drawn at this many instants evenly spaced in time (start and end included)."""


def robot_points(robot, q: np.ndarray) -> np.ndarray:
    """(joints + 2, 3) the base origin, every joint origin and the tip, by forward kinematics (Pinocchio) at q."""
    import pinocchio as pin

    pin.framesForwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    points = [np.zeros(3)] + [np.array(robot.data.oMi[j].translation) for j in range(1, robot.model.njoints)]
    points.append(np.array(robot.data.oMf[robot.tip_id].translation))
    return np.array(points)


def _draw_path(axis, plan: TaskPlan, planar: bool) -> None:
    times = plan.times
    target, achieved = plan.target.position, plan.achieved.position
    instants = np.unique(np.linspace(0, times.size - 1, ROBOT_INSTANTS).round().astype(int))
    shades = np.linspace(0.35, 0.9, instants.size)
    dims = (0, 1) if planar else (0, 1, 2)
    axis.plot(*(target[:, d] for d in dims), "--", color="#999999", lw=1.2, label="task path (target)")
    axis.plot(*(achieved[:, d] for d in dims), "-", color="#1f77b4", lw=1.6, label="tip (forward kinematics)")
    drawn = [target, achieved]
    for shade, k in zip(shades, instants):
        points = robot_points(plan.robot, plan.joints.position[k])
        drawn.append(points)
        color = (1 - shade, 1 - shade, 1 - shade)
        axis.plot(*(points[:, d] for d in dims), "-o", color=color, lw=2.2, ms=3.5)
        if planar:
            angle = plan.achieved.angle[k] if plan.achieved.angle is not None else None
            if angle is not None:
                tip = points[-1]
                scale = 0.08 * max(np.ptp(target[:, 0]), np.ptp(target[:, 1]), 1e-3)
                axis.annotate(
                    "",
                    xy=(tip[0] + scale * np.cos(angle), tip[1] + scale * np.sin(angle)),
                    xytext=(tip[0], tip[1]),
                    arrowprops={"arrowstyle": "->", "color": "#d62728", "lw": 1.2},
                )
            axis.annotate(f"t={times[k]:.3g}", (points[-1][0], points[-1][1]), textcoords="offset points", xytext=(4, 4), fontsize=7, color=color)
    for event in plan.singularity["events"]:  # where the tip is at the event's instant (refined between samples)
        where = plan.target_at(np.array([event["time"]])).position
        axis.plot(*(where[:, d] for d in dims), "x", color="#d62728", ms=9, mew=2)
    axis.set_xlabel("x [m]")
    axis.set_ylabel("y [m]")
    if planar:
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(True, alpha=0.3)
    else:
        axis.set_zlabel("z [m]", labelpad=2)
        extent = np.ptp(np.concatenate(drawn), axis=0)
        axis.set_box_aspect(np.maximum(extent, 0.05 * extent.max()))  # metres alike on the three axes
    axis.legend(loc="best", fontsize=7)
    axis.set_title(
        f"{plan.robot.name}: task path, robot at {instants.size} instants" + (", singular x" if plan.singularity["events"] else ""), fontsize=9
    )


def task_plan_figure_of(plan: TaskPlan):
    """The matplotlib Figure of a TaskPlan."""
    from matplotlib.figure import Figure

    planar = plan.robot.planar
    fig = Figure(figsize=(13, 8.5))  # a fixed layout: the constrained one doubles the drawing time
    grid = fig.add_gridspec(4, 2, width_ratios=[1.15, 1], left=0.06, right=0.9, bottom=0.07, top=0.93, wspace=0.18, hspace=0.3)
    path_axis = fig.add_subplot(grid[:, 0], projection=None if planar else "3d")
    _draw_path(path_axis, plan, planar)
    times = plan.times
    panels = [
        ("position", plan.joints.position, None),
        ("velocity", plan.joints.velocity, "velocity"),
        ("acceleration", plan.joints.acceleration, "acceleration"),
    ]
    first = None
    for row, (name, values, limit_name) in enumerate(panels):
        axis = fig.add_subplot(grid[row, 1], sharex=first)
        first = first or axis
        for j in range(plan.robot.dof):
            line = axis.plot(times, values[:, j], lw=1.4, label=plan.robot.joint_names[j])[0]
            limit = plan.limits.get(limit_name) if limit_name else None
            if limit is not None and np.isfinite(limit[j]):
                axis.axhline(limit[j], ls="--", lw=0.8, color=line.get_color())
                axis.axhline(-limit[j], ls="--", lw=0.8, color=line.get_color())
        if plan.joint_plan is not None:
            for t in plan.knot_times:
                axis.axvline(t, color="#cccccc", lw=0.6, zorder=0)
        axis.set_ylabel(f"joint {name}")
        axis.grid(True, alpha=0.3)
        if row == 0:
            axis.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    axis = fig.add_subplot(grid[3, 1], sharex=first)
    axis.plot(times, plan.sigma, color="#2ca02c", lw=1.4, label="sigma_min(J)")
    axis.axhline(plan.singularity["threshold"], ls="--", color="#d62728", lw=0.8, label="singular threshold")
    axis.plot([plan.singularity["time"]], [plan.singularity["sigma_min"]], "v", color="#d62728")
    axis.annotate(
        f"min {plan.singularity['sigma_min']:.3g} at t={plan.singularity['time']:.4g}",
        (plan.singularity["time"], plan.singularity["sigma_min"]),
        textcoords="offset points",
        xytext=(5, 6),
        fontsize=7,
    )
    axis.set_ylabel("sigma_min(J)")
    axis.set_xlabel("t [s]")
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize=7)
    error = plan.task_error()
    fig.suptitle(
        f"Task plan ({plan.space}, {plan.mapping}): T = {plan.duration:.4g} s, worst task error {error['position']:.2g} m / {error['orientation']:.2g} rad",
        fontsize=10,
    )
    return fig


def task_plan_figure(body, fmt: str = "png", samples: int = 201) -> bytes:
    """PNG or SVG bytes of the task plan of a body (validated and planned here), drawn from ``samples`` instants
    (the body's own samples / sample_period are for its response, often a few instants)."""
    from ..plot import _check_format

    fmt = _check_format(fmt)
    if not isinstance(body, dict):  # a validated request: its fields, validated again with the plot's samples
        body = body.model_dump(mode="json", exclude_unset=True)
    body = {**{k: v for k, v in body.items() if k not in ("samples", "sample_period")}, "samples": samples}
    return _render(task_plan_figure_of(task_plan(body)), fmt)
