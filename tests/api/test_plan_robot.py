"""/v1/plan with a robot: the task path by forward kinematics and its singularity (seed 003 Ex. 4, Fig. 9),
checked against the RP robot's closed form p = q2 (cos q1, sin q1), sigma_min(J) = min(|q2|, 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

RP_LINE = {
    "method": "quintic",
    "times": [0, 3],
    "start": {"position": [math.pi / 4, -1.0]},
    "goal": {"position": [-math.pi / 2, 1.0]},
    "robot": "rp-planar",
    "samples": 61,
}
"""Seed 003 Ex. 4 in radians and metres: q2 = -1 + 2 s(t) crosses 0 at t = 1.5, where the RP robot is singular."""


@pytest.fixture(scope="module")
def answer(client):
    response = client.post("/v1/plan", json=RP_LINE)
    assert response.status_code == 200, response.text
    return response.json()


def test_task_path_is_the_forward_kinematics_of_the_samples(answer):
    q = np.array(answer["samples"]["position"])
    task = answer["task_space"]
    assert task["task"] == "planar_position" and task["time"] == answer["samples"]["time"]
    expected = np.column_stack([q[:, 1] * np.cos(q[:, 0]), q[:, 1] * np.sin(q[:, 0]), np.zeros(len(q))])
    assert np.allclose(task["position"], expected, atol=1e-12)
    dq = np.array(answer["samples"]["velocity"])
    # d/dt q2 (cos q1, sin q1) = q2' (cos q1, sin q1) + q2 q1' (-sin q1, cos q1)
    velocity = np.column_stack(
        [dq[:, 1] * np.cos(q[:, 0]) - q[:, 1] * dq[:, 0] * np.sin(q[:, 0]), dq[:, 1] * np.sin(q[:, 0]) + q[:, 1] * dq[:, 0] * np.cos(q[:, 0])]
    )
    assert np.allclose(task["velocity"], velocity, atol=1e-12)


def test_the_singularity_is_found_where_q2_crosses_zero(answer):
    q = np.array(answer["samples"]["position"])
    report = answer["task_space"]["singularity"]
    assert np.allclose(report["samples"], np.minimum(np.abs(q[:, 1]), 1.0), atol=1e-12)
    assert report["time"] == pytest.approx(1.5, abs=1e-6) and report["sigma_min"] < 1e-6
    assert [e["time"] for e in report["events"]] == [pytest.approx(1.5, abs=1e-6)]


def test_robot_limits_apply_and_say_where_they_come_from(client):
    body = {**RP_LINE, "times": [0, 1]}  # q2 travels 2 m in 1 s: peak 15/8 * 2 = 3.75 m/s > the robot's 1.8 m/s
    answer = client.post("/v1/plan", json=body).json()
    check = answer["limits_check"]
    assert check["sources"]["velocity"] == "robot" and not check["satisfied"]
    violation = next(v for v in check["violations"] if v["quantity"] == "velocity" and v["joint"] == 1)
    assert violation["peak"] == pytest.approx(3.75, rel=1e-12) and violation["limit"] == 1.8


def test_a_robot_with_another_joint_count_is_a_422_naming_robot(client):
    response = client.post("/v1/plan", json={**RP_LINE, "robot": "rpr-planar"})
    assert response.status_code == 422
    assert "robot" in response.text and "2" in response.json()["detail"][0]["msg"]
    nxt = client.post("/v1/plan", json=RP_LINE)
    assert nxt.status_code == 200


PANDA_DEGREES = {
    "method": "quintic",
    "times": [0, 2],
    "start": {"position": [0, -45, 0, -135, 0, 90, 45]},
    "goal": {"position": [90, 0, 45, -90, 30, 120, 0]},
    "robot": "panda",
}
"""A Panda motion written in degrees (the catalogue's limits are in rad): joint 3 starts at -135, 43.9 times past its -3.0718 rad."""


def test_a_robot_motion_far_beyond_its_rad_limits_gets_a_note_on_units(client):
    answer = client.post("/v1/plan", json=PANDA_DEGREES).json()
    assert not answer["limits_check"]["satisfied"]
    first = answer["time_scaling"]["notes"][0]
    ratio = 135 / 3.0718  # joint 3's start against its lower bound, the largest excess of this motion
    assert first.startswith(f"the motion is {ratio:.3g} times beyond robot panda's own position limit (joint 3): the robot's limits are in rad and m")
    assert first.endswith("if the positions are in degrees, give them in rad (times pi/180)")


def test_the_same_motion_in_rad_gets_no_note_on_units(client):
    in_rad = {**PANDA_DEGREES, **{end: {"position": [math.radians(x) for x in PANDA_DEGREES[end]["position"]]} for end in ("start", "goal")}}
    answer = client.post("/v1/plan", json=in_rad).json()
    assert answer["limits_check"]["satisfied"]
    assert not any("rad and m" in note for note in answer["time_scaling"]["notes"])
