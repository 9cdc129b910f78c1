"""POST /v1/task-plan, /v1/task-plan/plot and /v1/min-time with a task-plan body, over HTTP."""

from __future__ import annotations

import math

import numpy as np
import pytest

from api.routes.task_plan import TASK_PLAN_EXAMPLES

SEED_002 = TASK_PLAN_EXAMPLES["seed_002_rpr_line"]["value"]
SEED_004 = TASK_PLAN_EXAMPLES["seed_004_pr_joint_spline"]["value"]


def test_seed_002_over_http(client):
    response = client.post("/v1/task-plan", json=SEED_002)
    assert response.status_code == 200, response.text
    body = response.json()
    middle = body["samples"]["time"].index(1.0)
    np.testing.assert_allclose(body["samples"]["position"][middle], [1.3641, 2.4943, -2.0239], atol=5e-5)
    np.testing.assert_allclose(body["samples"]["velocity"][middle], [-1.7125, -2.0145, 2.8415], atol=5e-5)
    assert body["task_error"]["position"] <= 1e-9 and body["task_error"]["orientation"] <= 1e-9
    assert body["ik"]["branch_switches"] == [] and body["singularity"]["events"] == []
    assert body["orientation_format"].startswith("angle phi")


def test_seed_004_over_http_reports_the_singular_start_and_goal(client):
    response = client.post("/v1/task-plan", json=SEED_004)
    assert response.status_code == 200, response.text
    body = response.json()
    np.testing.assert_allclose(body["joint_plan"]["knots"]["velocity"][1], [1.125, 0.0], atol=1e-12)
    np.testing.assert_allclose(body["joint_plan"]["knots"]["position"][1], [1.5 - math.sqrt(15) / 4, math.atan2(1, math.sqrt(15))], atol=1e-12)
    assert [e["time"] for e in body["singularity"]["events"]] == [0.0, 4.0]


def test_plot_is_a_png(client):
    response = client.post("/v1/task-plan/plot", json=SEED_004)
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    assert response.content[:8] == b"\x89PNG\r\n\x1a\n" and len(response.content) > 20_000
    svg = client.post("/v1/task-plan/plot?format=svg", json=SEED_002)
    assert svg.status_code == 200 and b"<svg" in svg.content[:500]


def test_unknown_robot_is_422_naming_the_robot(client):
    response = client.post("/v1/task-plan", json={**SEED_002, "robot": "r2d2"})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert detail["loc"][-1] == "robot" and "r2d2" in detail["msg"] and "panda" in detail["msg"]


def test_a_dh_row_with_a_wrong_field_is_422(client):
    robot = {"dh": {"joints": [{"type": "revolute", "a": 1.0, "lenght": 2}]}}
    response = client.post("/v1/task-plan", json={**SEED_002, "robot": robot})
    assert response.status_code == 422
    assert "lenght" in response.text


def test_unreachable_line_is_422_naming_the_time(client):
    body = {
        "robot": "pr-planar",
        "task_space": "position",
        "path": {"type": "line", "start": [0, 0.5, 0], "goal": [1, 1.5, 0]},
        "timing": {"duration": 2},
        "samples": 201,
    }
    response = client.post("/v1/task-plan", json=body)
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert detail["type"] == "unreachable" and "t = " in detail["msg"] and 0.9 < detail["time"] < 1.2 and detail["residual"] > 0


def test_bad_pose_is_422(client):
    body = {**SEED_002, "path": {"type": "line", "start": [5.2, 1.5], "goal": [2.2, -2.5, 0]}}
    assert client.post("/v1/task-plan", json=body).status_code == 422


def test_min_time_accepts_a_task_plan_body(client):
    a = math.sqrt(0.5)
    body = {
        "method": "task_plan",
        "robot": "rp-planar",
        "task_space": "position",
        "path": {"type": "line", "start": [-a, -a, 0], "goal": [a, a, 0]},
        "timing": {"duration": 3},
        "initial_configuration": [math.pi / 4, -1],
        "methods": ["uniform_scaling", "toppra", "ruckig"],
    }
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 200, response.text
    result = response.json()
    assert list(result["methods"]) == ["uniform_scaling", "toppra", "ruckig"]
    assert result["methods"]["uniform_scaling"]["duration"] == pytest.approx(2.4028, abs=5e-4)  # seed 003's T*
    assert result["methods"]["ruckig"]["status"] == "not_applicable"
    assert result["fastest_same_path"] == "toppra"


def test_a_joint_min_time_body_still_works(client):
    body = {
        "method": "cubic_spline",
        "times": [1, 2, 2.5, 4],
        "positions": [45, 90, -45, 45],
        "limits": {"velocity": 250, "acceleration": 1000},
        "methods": ["uniform_scaling"],
    }
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 200 and response.json()["methods"]["uniform_scaling"]["duration"] == pytest.approx(3.6973, abs=5e-4)


def test_a_five_joint_arm_asked_for_a_pose_is_422_suggesting_position(client):
    from tests.planner.task.test_task_plan import FIVE_JOINT_POSE_LINE

    body = FIVE_JOINT_POSE_LINE
    for path in ("/v1/task-plan", "/v1/task-plan/plot"):
        response = client.post(path, json=body)
        assert response.status_code == 422, response.text
        detail = response.json()["detail"][0]
        assert detail["loc"][-1] == "task_space" and "5 joints cannot follow a 6-D pose" in detail["msg"] and "'position'" in detail["msg"]
