"""A point-to-point move that does not move (start == goal, at rest, no duration): the zero-length motion Ruckig answers.

References: Ruckig's own answer for the same joints and limits (duration 0, Result.Working), and the response's
invariants (every number finite, every derivative and peak 0, the one sample instant the start, limits satisfied).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import ruckig

import planner
from planner.min_time import min_time
from planner.plot import plan_figure

LIMITS = {"velocity": [1.0, 2.0, 0.5], "acceleration": [1.5, 3.0, 1.0], "jerk": [4.0, 9.0, 2.0]}
METHODS = ["double_s", "trapezoidal"]


def ruckig_duration(position: list[float], limits: dict) -> float:
    dof = len(position)
    generator, parameters, trajectory = ruckig.Ruckig(dof), ruckig.InputParameter(dof), ruckig.Trajectory(dof)
    parameters.current_position, parameters.target_position = position, position
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = limits["velocity"], limits["acceleration"], limits["jerk"]
    assert generator.calculate(parameters, trajectory) == ruckig.Result.Working
    return trajectory.duration


def numbers(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in numbers(v)]
    return [value] if isinstance(value, float) else []


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("position", [[0.7], [0.7, -1.25, 3.0]])
@pytest.mark.parametrize("synchronization", ["time", "phase", "none"])
def test_start_equal_to_goal_is_the_zero_length_motion_ruckig_gives(method, position, synchronization):
    limits = {k: v[: len(position)] for k, v in LIMITS.items()}
    body = {"method": method, "positions": [position, position], "limits": limits, "synchronization": synchronization, "start_time": 1.5}
    response = planner.plan(body)
    assert response["duration"] == ruckig_duration(position, limits) == 0.0
    assert response["breaks"] == [1.5, 1.5]
    assert all(math.isfinite(x) for x in numbers(response))
    samples = response["samples"]
    assert samples["time"] == [1.5] and samples["position"] == [position]
    assert samples["velocity"] == samples["acceleration"] == samples["jerk"] == [[0.0] * len(position)]
    for quantity in ("velocity", "acceleration", "jerk"):
        assert [(p["value"], p["time"]) for p in response["peaks"][quantity]] == [(0.0, 1.5)] * len(position)
    assert response["knots"]["position"] == [position, position] and response["knots"]["velocity"] == [[0.0] * len(position)] * 2
    assert response["limits_check"] == {"satisfied": True, "violations": []}
    assert response["time_scaling"]["factor"] == 1.0 and response["time_scaling"]["binding"] is None
    assert response["solver"]["minimum_durations"] == [[0.0] * len(position)] and response["solver"]["binding_phases"] == []
    for basis in ("local", "absolute", "normalized"):
        assert planner.plan({**body, "basis": basis})["segments"][0]["coefficients"] == [
            [q, 0.0, 0.0] + [0.0] * (method == "double_s") for q in position
        ]


@pytest.mark.parametrize("method", METHODS)
def test_the_zero_length_motion_is_valid_in_every_output_option(method):
    body = {"method": method, "positions": [[0.5, 2.0]] * 3, "limits": {"velocity": 1, "acceleration": 2, "jerk": 5, "position": [-3, 3]}}
    for extra in (
        {"sample_period": 0.01, "duration_rounding": "up_to_period"},
        {"samples": 7},
        {"time_scaling": "apply"},
        {"profile_format": "ros2"},
    ):
        response = planner.plan({**body, **extra})
        text = json.dumps(response, allow_nan=False)  # no NaN or Infinity anywhere
        assert response["duration"] == 0.0 and "NaN" not in text
    rounding = planner.plan({**body, "sample_period": 0.01, "duration_rounding": "up_to_period"})["duration_rounding"]
    assert (rounding["periods"], rounding["factor"], rounding["duration"]) == (0, 1.0, 0.0)
    points = planner.plan({**body, "profile_format": "ros2"})["samples"]["points"]
    assert len(points) == 1 and points[0]["time_from_start"] == {"sec": 0, "nanosec": 0}
    extremes = planner.plan(body)["position_extremes"]
    assert [(e["min"], e["max"], e["min_time"], e["max_time"]) for e in extremes] == [(0.5, 0.5, 0.0, 0.0), (2.0, 2.0, 0.0, 0.0)]
    assert plan_figure(body, "svg").startswith(b"<?xml") or b"<svg" in plan_figure(body, "svg")[:500]
    compared = min_time(body)
    assert compared["fastest"] is None and all(entry["status"] == "not_applicable" for entry in compared["methods"].values())


def test_a_joint_that_moves_keeps_the_others_still_as_before():
    moving = planner.plan({"method": "double_s", "positions": [[1, 2], [1, 3]], "limits": {"velocity": 1, "acceleration": 1, "jerk": 1}})
    assert moving["duration"] == pytest.approx(4 * (1 / 2) ** (1 / 3), rel=1e-12)  # 4 (dq / (2 J))^(1/3) = 3.1748 s: no limit reached
    assert np.all(np.array(moving["samples"]["position"])[:, 0] == 1.0)
