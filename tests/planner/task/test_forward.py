"""planner.task.forward_report: the task view of a joint plan (seed 003 Ex. 4: the RP robot crosses q2 = 0)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner.errors import InvalidProblem
from planner.robots import catalogue_robot
from planner.task import forward_report, singularity_report


def seed_003_plan(samples: int = 101):
    return planner.solve(
        {"method": "quintic", "times": [0, 3], "start": {"position": [math.pi / 4, -1]}, "goal": {"position": [-math.pi / 2, 1]}, "samples": samples}
    )


def test_seed_003_cartesian_path_and_the_singularity_at_half_time():
    plan = seed_003_plan(100)  # no sample at T/2: the minimum is found between samples
    robot = catalogue_robot("rp-planar")
    times = plan.sample_times()
    report = forward_report(plan.trajectory, robot, times)
    q = plan.trajectory(times, 0)
    assert report["task"] == "planar_position"
    # p = q2 (cos q1, sin q1): the seed's kinematics
    np.testing.assert_allclose(report["position"][:, :2], q[:, 1:2] * np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0])]), atol=1e-12)
    # J = [[-q2 s1, c1], [q2 c1, s1]] has singular values |q2| and 1: sigma_min = |q2|
    np.testing.assert_allclose(report["singularity"]["samples"], np.minimum(np.abs(q[:, 1]), 1.0), atol=1e-12)
    singular = report["singularity"]
    assert singular["refined"] and singular["time"] == pytest.approx(1.5, abs=1e-6) and singular["sigma_min"] < 1e-6
    assert len(singular["events"]) == 1 and singular["events"][0]["time"] == pytest.approx(1.5, abs=1e-6)
    velocity = plan.trajectory(times, 1)
    np.testing.assert_allclose(report["velocity"], [robot.task_jacobian(qk, "planar_position") @ vk for qk, vk in zip(q, velocity)], atol=1e-12)
    # the tip passes through the base at T/2
    np.testing.assert_allclose(plan.trajectory(np.array([1.5]), 0)[0, 1], 0.0, atol=1e-14)


def test_pose_task_of_a_panda_joint_plan_matches_pinocchio():
    robot = catalogue_robot("panda")
    plan = planner.solve(
        {
            "method": "quintic",
            "times": [0, 2],
            "start": {"position": [0, -0.3, 0, -2.2, 0, 2.0, 0.785]},
            "goal": {"position": [0.4, 0.1, -0.2, -1.8, 0.1, 1.9, 0.5]},
        }
    )
    times = plan.sample_times()
    report = forward_report(plan.trajectory, robot, times, "pose")
    for k in (0, 50, 100):
        q = plan.trajectory(times[k : k + 1], 0)[0]
        frame = robot.forward(q)
        np.testing.assert_allclose(report["position"][k], frame[:3, 3], atol=1e-12)
        value = robot.task_value(q, "pose")
        assert abs(abs(float(np.dot(report["orientation"][k], value[3:]))) - 1) < 1e-12
    assert report["singularity"]["events"] == [] and report["singularity"]["sigma_min"] > 0.01


def test_wrong_joint_count_is_refused():
    with pytest.raises(InvalidProblem, match="2 joints"):
        forward_report(seed_003_plan().trajectory, catalogue_robot("panda"), np.linspace(0, 3, 5))


def test_singular_events_are_the_runs_below_the_threshold():
    times = np.arange(8.0)
    sigma = np.array([0.5, 1e-4, 1e-5, 0.3, 0.2, 1e-6, 0.4, 0.9])
    report = singularity_report(times, sigma, 1e-3)
    assert [(e["start_time"], e["end_time"], e["time"]) for e in report["events"]] == [(1.0, 2.0, 2.0), (5.0, 5.0, 5.0)]
    assert report["sigma_min"] == 1e-6 and report["time"] == 5.0
