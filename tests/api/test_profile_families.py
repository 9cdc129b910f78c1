"""The trapezoidal and double_s families over HTTP: /v1/plan, /v1/plot, /v1/min-time, and their 422s."""

from __future__ import annotations

import math

import pytest

import planner
from tests.planner.profiles.test_double_s import LOWER_PLATEAU_CASE, REFUSED_CASE

TRAPEZOIDAL = {"method": "trapezoidal", "positions": [[0, 0], [1, -2]], "limits": {"velocity": [1, 1.5], "acceleration": [2, 1]}}
DOUBLE_S = {
    "method": "double_s",
    "positions": [[0, 0], [1, -2]],
    "limits": {"velocity": [1, 1.5], "acceleration": [2, 1], "jerk": 10},
    "synchronization": "phase",
}


@pytest.mark.parametrize("body", [TRAPEZOIDAL, DOUBLE_S], ids=lambda b: b["method"])
def test_plan_is_the_librarys(client, body):
    response = client.post("/v1/plan", json={**body, "samples": 5})
    assert response.status_code == 200, response.text
    served = response.json()
    local = planner.plan({**body, "samples": 5})
    assert served["duration"] == local["duration"]
    assert served["breaks"] == local["breaks"]
    assert served["limits_check"]["satisfied"] is True
    assert served["solver"]["binding_phases"] == local["solver"]["binding_phases"]
    assert served["samples"]["position"][-1] == pytest.approx([1, -2], abs=1e-12)
    expected = 2 * math.sqrt(2 / 1) if body["method"] == "trapezoidal" else planner.solve(body).duration  # joint 1: triangular, 2 sqrt(dq/A)
    assert served["duration"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("body", [TRAPEZOIDAL, DOUBLE_S], ids=lambda b: b["method"])
def test_plot_renders(client, body):
    for query in ("format=svg", "format=svg&kind=min-time"):
        response = client.post(f"/v1/plot?{query}", json=body)
        assert response.status_code == 200, response.text
        assert response.text.lstrip().startswith("<?xml") and len(response.text) > 10_000


@pytest.mark.parametrize("body", [TRAPEZOIDAL, DOUBLE_S], ids=lambda b: b["method"])
def test_min_time_baseline_is_the_profiles_own_minimum(client, body):
    response = client.post("/v1/min-time", json={**body, "methods": ["uniform_scaling", "ruckig"]})
    assert response.status_code == 200, response.text
    answer = response.json()
    duration = planner.solve(body).duration
    assert answer["baseline"]["factor"] == pytest.approx(1.0, rel=1e-9)  # already at the limits
    assert answer["methods"]["uniform_scaling"]["duration"] == pytest.approx(duration, rel=1e-9)
    assert answer["methods"]["ruckig"]["status"] == "ok"
    if body["method"] == "trapezoidal":  # time-synchronized minimum time: Ruckig (unlimited jerk) cannot be faster
        assert answer["methods"]["ruckig"]["duration"] >= duration * (1 - 1e-9)


def test_bad_bodies_get_422_naming_the_field(client):
    response = client.post("/v1/plan", json={**TRAPEZOIDAL, "duration": 1.0})
    assert response.status_code == 422
    message = response.json()["detail"][0]["msg"]
    assert "would need limits.acceleration" in message or "would need limits.velocity" in message
    response = client.post("/v1/plan", json={**DOUBLE_S, "start_velocity": [0.1, 0.1]})
    assert response.status_code == 422 and "collinear" in response.json()["detail"][0]["msg"]
    response = client.post("/v1/plan", json={"method": "double_s", "positions": [0, 1], "limits": {"velocity": 1}})
    assert response.status_code == 422 and "limits.acceleration and limits.jerk" in response.json()["detail"][0]["msg"]


def one_joint_double_s(case: tuple) -> dict:
    """A one-joint double_s body from (start, goal, start velocity, end velocity, V, A, J)."""
    start, goal, start_velocity, end_velocity, velocity, acceleration, jerk = case
    return {
        "method": "double_s",
        "positions": [[start], [goal]],
        "start_velocity": [start_velocity],
        "end_velocity": [end_velocity],
        "limits": {"velocity": velocity, "acceleration": acceleration, "jerk": jerk},
    }


def test_a_duration_no_jerk_limited_profile_takes_is_a_422_saying_so_not_infeasible(client):
    # neither the shapes built here nor Ruckig take 1.7 x this move's minimum (tests/planner/profiles/test_double_s.py): the
    # answer is shape_not_supported with what to change and Ruckig's duration, never "infeasible"
    body = one_joint_double_s(REFUSED_CASE)
    minimum = planner.solve(body).duration
    response = client.post("/v1/plan", json={**body, "duration": 1.7 * minimum})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert detail["type"] == "shape_not_supported"
    assert "duration" in detail["msg"] and "per Ruckig's calculation too" in detail["msg"] and "give a duration nearer" in detail["msg"]
    assert "infeasible" not in detail["type"]


def test_a_duration_only_lower_acceleration_plateaus_take_is_planned(client):
    # Ruckig takes exactly 1.2 x this move's minimum with lower acceleration plateaus; the planner builds it too
    body = one_joint_double_s(LOWER_PLATEAU_CASE)
    minimum = planner.solve(body).duration
    response = client.post("/v1/plan", json={**body, "duration": 1.2 * minimum})
    assert response.status_code == 200
    assert planner.solve({**body, "duration": 1.2 * minimum}).duration == pytest.approx(1.2 * minimum, rel=1e-12)


def test_shape_not_supported_maps_to_422():
    from api.errors import PLANNER_ERROR_STATUS
    from planner.errors import InfeasibleProblem, ShapeNotSupported

    assert PLANNER_ERROR_STATUS[ShapeNotSupported] == 422 and not issubclass(ShapeNotSupported, InfeasibleProblem)
