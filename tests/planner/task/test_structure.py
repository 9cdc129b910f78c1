"""The parts of a task plan: immutable mapping results, the time scaling as a new plan, the joint-spline families
from the registry, ``Robot.with_position_limits`` and ``planner.task.forward.plan_response``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import planner
from planner.contract import response, to_json_types
from planner.errors import InvalidProblem
from planner.families import FAMILIES
from planner.robots import catalogue_robot
from planner.task import TaskPlan, forward_report, parse_task_plan, plan_response, task_plan
from planner.task.mapping import JointSplineResult, PointwiseResult
from planner.task.schema import TASK_SPACE_FAMILIES

RP_LINE = {
    "robot": "rp-planar",
    "task_space": "planar_position",
    "path": {"type": "line", "start": [0.5, 0.5], "goal": [-0.5, 0.6]},
    "timing": {"duration": 1},
    "initial_configuration": [math.pi / 4, 0.7],
    "samples": 21,
    "limits": {"velocity": 0.5},
}
"""The RP robot along a line its velocity limit cannot follow in 1 s."""


def test_time_scaled_is_a_new_plan_at_the_scaled_instants_with_the_rates_divided():
    plan = TaskPlan(parse_task_plan(RP_LINE), catalogue_robot("rp-planar"))
    factor = plan.time_scaling["factor"]
    assert factor > 1 and plan.time_scaling["applied"] is False and plan.time_scaling["binding"]["quantity"] == "velocity"
    before = plan.joints.velocity.copy()
    scaled = plan.time_scaled(factor)
    assert scaled is not plan and plan.time_scaling["applied"] is False and scaled.time_scaling["applied"] is True
    np.testing.assert_array_equal(plan.joints.velocity, before)  # the first plan is untouched
    assert scaled.duration == pytest.approx(factor * plan.duration, rel=1e-12)
    np.testing.assert_allclose(scaled.times, plan.times * factor, rtol=1e-12)
    np.testing.assert_allclose(scaled.joints.position, plan.joints.position, atol=1e-9)  # the same path
    np.testing.assert_allclose(scaled.joints.velocity, plan.joints.velocity / factor, atol=1e-9)
    assert np.abs(scaled.joints.velocity).max() == pytest.approx(0.5, rel=1e-6)  # the binding limit, reached
    assert scaled.law_description["duration"] == pytest.approx(factor, rel=1e-12)
    assert task_plan({**RP_LINE, "time_scaling": "apply"}).response() == scaled.response()


def test_the_mapping_results_are_immutable_and_say_how_the_peaks_were_found():
    pointwise = task_plan(RP_LINE)
    spline = task_plan({**RP_LINE, "mapping": "joint_spline"})
    assert isinstance(pointwise.mapped, PointwiseResult) and isinstance(spline.mapped, JointSplineResult)
    for plan in (pointwise, spline):
        with pytest.raises(dataclasses.FrozenInstanceError):
            plan.mapped.times = None
        with pytest.raises(dataclasses.FrozenInstanceError):
            plan.report.limits_check = None
    assert pointwise.joint_plan is None and pointwise.response()["peaks_from"] == "samples"
    assert spline.response()["peaks_from"] == "exact"
    peak = spline.joint_plan.peak_lists["velocity"]
    assert [p["value"] for p in spline.response()["peaks"]["velocity"]] == [float(v) for v in peak[0]]


def test_the_joint_spline_families_are_the_registry_s_task_space_ones():
    assert TASK_SPACE_FAMILIES == tuple(name for name, family in FAMILIES.items() if family.task_space)
    assert {"cubic_spline", "via_points"} <= set(TASK_SPACE_FAMILIES) and "quintic" not in TASK_SPACE_FAMILIES
    with pytest.raises(InvalidProblem) as raised:
        task_plan({**RP_LINE, "mapping": "joint_spline", "joint_spline": {"method": "quintic"}})
    assert tuple(raised.value.errors[0]["loc"])[-2:] == ("joint_spline", "method")


def test_with_position_limits_is_a_copy_with_its_own_bounds_and_workspace():
    robot = catalogue_robot("rpr-planar")
    lower, upper = np.array([-1.0, 0.5, -2.0]), np.array([1.0, 3.0, 2.0])
    bounded = robot.with_position_limits(lower, upper)
    assert bounded is not robot and bounded.data is not robot.data and bounded.model is robot.model
    np.testing.assert_array_equal(bounded.position_limits, np.column_stack([lower, upper]))
    assert np.isinf(robot.position_limits[0]).all() and robot.position_limits[1, 0] == 0  # the original keeps its own
    q = np.array([0.3, 2.0, -0.4])
    assert bounded.within_limits(q) and not bounded.within_limits(np.array([1.5, 2.0, -0.4])) and robot.within_limits(np.array([1.5, 2.0, -0.4]))
    np.testing.assert_array_equal(bounded.forward(q), robot.forward(q))


def test_plan_response_is_the_contract_s_plus_the_task_space_of_the_robot():
    body = {"method": "quintic", "times": [0, 3], "start": {"position": [math.pi / 4, -1]}, "goal": {"position": [-math.pi / 2, 1]}}
    plan = planner.solve({**body, "robot": "rp-planar", "samples": 31})
    full = plan_response(plan)
    assert list(full) == [*response(plan), "task_space"]
    times = plan.sample_times()
    assert full["task_space"] == to_json_types(forward_report(plan.trajectory, catalogue_robot("rp-planar"), times))
    assert full["task_space"]["singularity"]["time"] == pytest.approx(1.5, abs=1e-6)  # q2 = 0 at T/2 (seed 003)
    assert list(plan_response(plan, fields=("duration", "task_space"))) == ["duration", "task_space"]
    assert list(plan_response(plan, fields=("duration",))) == ["duration"]
    assert "task_space" not in plan_response(planner.solve({**body, "samples": 31}))
