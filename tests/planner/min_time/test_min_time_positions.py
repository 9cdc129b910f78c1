"""Position bounds in the minimum-time comparison: a method is ok only if its motion stays within them
(every method checks velocity to jerk itself; positions are checked for all of them in one place), and a
robot's limits stand in for the body's."""

from __future__ import annotations

import numpy as np
import pytest

from planner.errors import InvalidProblem
from planner.min_time import min_time, parse_min_time
from planner.robots import catalogue_robot

FLOORED = {"method": "four_three_four", "times": [0, 2, 4, 6], "positions": [0, 0, 90, 90], "limits": {"position": [0, 90], "velocity": 30}}
"""Seed 000's doubly degenerate 4-3-4 (q0 = q1, q2 = qf), floored at q0 and capped at qf."""


def test_every_answer_leaving_the_bounds_is_refused():
    unbounded = {**FLOORED, "limits": {"velocity": 30}, "include_samples": True, "samples": 2001}
    free = min_time(unbounded)["methods"]
    bounded = min_time({**FLOORED, "include_samples": True, "samples": 2001})["methods"]
    left = []
    for name, entry in free.items():
        if entry["status"] != "ok":
            continue
        position = np.asarray(entry["samples"]["position"], dtype=float)
        if position.min() < -1e-9 or position.max() > 90 + 1e-9:  # dense samples of its own motion leave [0, 90]
            left.append(name)
            assert bounded[name]["status"] == "failed" and "position bounds" in bounded[name]["message"]
    # the planned 4-3-4 dips to -4.74609375 at t = 1.5 (seed 000, eq. (29)): uniform scaling keeps that path
    assert "uniform_scaling" in left and bounded["uniform_scaling"]["status"] == "failed"
    assert "does not change positions" in bounded["uniform_scaling"]["message"]
    for entry in bounded.values():  # whatever is still ok stays inside, by its own dense samples
        if entry["status"] == "ok":
            position = np.asarray(entry["samples"]["position"], dtype=float)
            assert position.min() >= -1e-9 and position.max() <= 90 + 1e-9


def test_robot_limits_stand_in_for_the_body_and_the_body_overrides():
    panda = catalogue_robot("panda")
    positions = [[0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], [0.3, 0.2, -0.1, -1.3, 0.1, 1.7, 0.2]]
    motion = {"method": "quintic", "times": [0, 1], "start": {"position": positions[0]}, "goal": {"position": positions[1]}, "robot": "panda"}
    request = parse_min_time(motion)
    assert np.array_equal(request.limit_arrays["velocity"], panda.velocity_limits)
    assert np.array_equal(request.limit_arrays["jerk"], panda.jerk_limits)
    body = {**motion, "limits": {"velocity": 1.0}}
    request = parse_min_time(body)
    assert np.array_equal(request.limit_arrays["velocity"], np.ones(7))
    assert np.array_equal(request.limit_arrays["acceleration"], panda.acceleration_limits)
    result = min_time({**body, "methods": ["uniform_scaling"]})["methods"]["uniform_scaling"]
    # rest-to-rest quintic over [0, T]: peak velocity 15/8 |dq| / T, so the velocity limit 1 alone needs T = 15/8 * 0.2
    assert result["status"] == "ok" and result["duration"] >= 15 / 8 * 0.2 * (1 - 1e-12)


def test_a_robot_without_limits_needs_them_in_the_body():
    body = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [[0, 0.5, 0], [0.1, 1, 0.1], [0.2, 1.2, 0.2]], "robot": "rpr-planar"}
    with pytest.raises(InvalidProblem, match="the robot gives no velocity, acceleration or jerk limit"):
        parse_min_time(body)
    assert parse_min_time({**body, "limits": {"velocity": 1}}).limit_arrays["velocity"].tolist() == [1, 1, 1]
