"""GET /v1/robots and /v1/robots/{name} over HTTP: the catalogue, one robot's table, limits and frames, 404s."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.robots import CATALOGUE, Robot, catalogue_robot


def test_list_has_every_catalogue_robot(client):
    response = client.get("/v1/robots")
    assert response.status_code == 200
    listing = response.json()
    assert [r["name"] for r in listing] == list(CATALOGUE)
    panda = next(r for r in listing if r["name"] == "panda")
    assert panda["dof"] == 7 and panda["joint_types"] == ["revolute"] * 7 and panda["convention"] == "modified" and not panda["closed_form"]
    pr = next(r for r in listing if r["name"] == "pr-planar")
    assert pr["joint_types"] == ["prismatic", "revolute"] and pr["closed_form"] and pr["source"] == "seed 004, Exercise 4"
    assert all(set(r) == {"name", "title", "source", "dof", "joint_types", "convention", "closed_form"} for r in listing)


def test_one_robot_has_its_table_limits_and_frames(client):
    response = client.get("/v1/robots/panda")
    assert response.status_code == 200
    assert "null" not in response.text and "NaN" not in response.text and "Infinity" not in response.text
    panda = response.json()
    assert panda["dh"]["convention"] == "modified" and len(panda["dh"]["joints"]) == 7
    assert panda["dh"]["joints"][4] == {"name": "panda_joint5", "type": "revolute", "a": -0.0825, "alpha": -math.pi / 2, "d": 0.384, "offset": 0.0}
    assert panda["joints"][5]["position"] == {"min": -0.0175, "max": 3.7525} and panda["joints"][1]["jerk"] == 3750.0
    assert "Limits for Panda" in panda["sources"]["joints[*].position"]
    frames = {f["name"]: f for f in panda["frames"]}
    assert frames["flange"]["parent_joint"] == "panda_joint7" and frames["dh_frame_0"]["parent_joint"] == "universe"
    robot = catalogue_robot("panda")
    q = panda["tip_pose_at_zero"]["q"]
    assert np.abs(np.array(frames["flange"]["pose"]) - robot.forward(q)).max() < 1e-12
    # the served table rebuilds the same robot
    rebuilt = Robot.from_dh(panda["dh"], tool=panda["tool"], base=panda["base"])
    for sample in np.random.default_rng(0).uniform(-1, 1, (5, 7)):
        assert np.abs(rebuilt.forward(sample) - robot.forward(sample)).max() < 1e-12


def test_absent_limits_are_left_out(client):
    rpr = client.get("/v1/robots/rpr-planar").json()
    assert rpr["joints"][1] == {"name": "q2", "type": "prismatic", "position": {"min": 0.0}}
    assert rpr["joints"][0] == {"name": "q1", "type": "revolute"}
    assert rpr["tasks"] == ["planar", "planar_position", "position", "pose"] and rpr["planar"]
    assert "null" not in json.dumps(rpr)


@pytest.mark.parametrize("name", ["kuka", "Panda", "panda.json", "..%2Fcatalogue", "x" * 300])
def test_unknown_name_is_404_listing_the_names(client, name):
    response = client.get(f"/v1/robots/{name}")
    assert response.status_code == 404
    detail = response.json()["detail"]
    if isinstance(detail, list):
        assert detail[0]["type"] == "not_found" and detail[0]["loc"] == ["path", "name"]
        assert all(robot in detail[0]["msg"] for robot in CATALOGUE)
        assert len(detail[0]["msg"]) < 300


def test_robots_are_in_the_openapi_document(client):
    openapi = client.get("/openapi.json").json()
    listing = openapi["paths"]["/v1/robots"]["get"]["responses"]["200"]["content"]["application/json"]["schema"]
    assert listing["items"]["$ref"].endswith("/RobotSummary")
    detail = openapi["paths"]["/v1/robots/{name}"]["get"]["responses"]
    assert detail["200"]["content"]["application/json"]["schema"]["$ref"].endswith("/RobotDetail")
    assert detail["404"]["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorResponse")
    assert "JointLimits" in openapi["components"]["schemas"] and "DHGeometry" in openapi["components"]["schemas"]


def test_an_unreachable_target_maps_to_422():
    from api.errors import planner_error_status
    from planner.errors import InfeasibleProblem, Unreachable

    error = Unreachable(
        "target 2 (t = 1 s) is unreachable", loc=("targets", 2), details={"index": 2, "time": 1.0, "target": [1.5, 0, 0], "residual": 0.25}
    )
    assert isinstance(error, InfeasibleProblem) and planner_error_status(error) == 422
    assert error.errors[0] == {
        "loc": ("targets", 2),
        "msg": "target 2 (t = 1 s) is unreachable",
        "type": "unreachable",
        "index": 2,
        "time": 1.0,
        "target": [1.5, 0, 0],
        "residual": 0.25,
    }
