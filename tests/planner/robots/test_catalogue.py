"""The robot catalogue: every file loads, its limits are the file's (Panda's and UR5e's the makers' published ones),
descriptions are JSON without null/NaN/infinity; bad robot specs are typed errors naming the field and the fix."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.errors import InvalidProblem
from planner.robots import CATALOGUE, Robot, catalogue_robot, parse_robot_spec, robot_from_spec
from planner.robots.schema import MAX_ROBOT_JOINTS

FOLDER = Path(__file__).resolve().parents[3] / "planner" / "robots" / "catalogue"
FILES = sorted(FOLDER.glob("*.json"))
PANDA_PUBLISHED = {  # Franka Control Interface documentation, "Limits for Panda" (joint space)
    "position": [
        (-2.8973, 2.8973),
        (-1.7628, 1.7628),
        (-2.8973, 2.8973),
        (-3.0718, -0.0698),
        (-2.8973, 2.8973),
        (-0.0175, 3.7525),
        (-2.8973, 2.8973),
    ],
    "velocity": [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    "acceleration": [15, 7.5, 10, 12.5, 15, 20, 20],
    "jerk": [7500, 3750, 5000, 6250, 7500, 10000, 10000],
}


def test_the_catalogue_lists_every_file_and_the_issue_robots():
    assert sorted(CATALOGUE) == sorted(json.loads(f.read_text())["name"] for f in FILES)
    assert {"rpr-planar", "pr-planar", "rp-planar", "3r-planar", "panda", "ur5e"} <= set(CATALOGUE)
    assert [CATALOGUE[n]["dof"] for n in ("rpr-planar", "pr-planar", "rp-planar", "3r-planar", "panda", "ur5e")] == [3, 2, 2, 3, 7, 6]


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_every_entry_loads_with_the_limits_of_its_file(path):
    entry = json.loads(path.read_text())
    robot = catalogue_robot(entry["name"])
    rows = entry["robot"]["dh"]["joints"]
    assert robot.dof == len(rows) and robot.joint_types == [row["type"] for row in rows]
    assert robot.joint_names == [row["name"] for row in rows]
    assert entry["source"] and entry["sources"]  # every file says where its numbers come from
    for j, row in enumerate(rows):
        lower, upper = row.get("position") or (None, None)
        assert robot.position_limits[j, 0] == (-math.inf if lower is None else lower)
        assert robot.position_limits[j, 1] == (math.inf if upper is None else upper)
        for quantity, values in (("velocity", robot.velocity_limits), ("acceleration", robot.acceleration_limits), ("jerk", robot.jerk_limits)):
            if quantity in row:
                assert values[j] == row[quantity]
            else:
                assert values is None or values[j] == math.inf
    # the catalogue's one model, each call with its own Pinocchio workspace (threads never share one)
    by_name, by_spec = robot_from_spec(entry["name"]), robot_from_spec({"name": entry["name"]})
    assert by_name.model is robot.model and by_spec.model is robot.model and len({id(robot.data), id(by_name.data), id(by_spec.data)}) == 3


def test_panda_has_the_published_limits():
    robot = catalogue_robot("panda")
    assert robot.position_limits.tolist() == [list(pair) for pair in PANDA_PUBLISHED["position"]]
    for quantity in ("velocity", "acceleration", "jerk"):
        assert getattr(robot, f"{quantity}_limits").tolist() == PANDA_PUBLISHED[quantity]


def test_panda_and_ur5e_reach_their_known_poses():
    """Panda at q = 0 (Franka's modified DH table): flange at x = a4 + a5 + a7 = 0.0825 - 0.0825 + 0.088 m,
    z = d1 + d3 + d5 - d_flange = 0.333 + 0.316 + 0.384 - 0.107 m, its z axis pointing down; UR5e at q = 0: flange at
    (a2 + a3, -(d4 + d6), d1 - d5) (Universal Robots' table)."""
    panda = catalogue_robot("panda")
    pose = panda.forward(np.zeros(7))
    assert pose[:3, 3] == pytest.approx([0.088, 0.0, 0.926], abs=1e-12)
    assert pose[:3, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)
    ur5e = catalogue_robot("ur5e")
    assert ur5e.forward(np.zeros(6))[:3, 3] == pytest.approx([-0.425 - 0.3922, -(0.1333 + 0.0996), 0.1625 - 0.0997], abs=1e-12)


def _no_null_or_non_finite(value, where="description"):
    if isinstance(value, dict):
        for key, item in value.items():
            _no_null_or_non_finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _no_null_or_non_finite(item, f"{where}[{i}]")
    else:
        assert value is not None, f"{where} is null"
        if isinstance(value, float):
            assert math.isfinite(value), f"{where} = {value}"


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_describe_is_json_without_null_nan_or_infinity(name):
    robot = catalogue_robot(name)
    description = robot.describe()
    json.dumps(description, allow_nan=False)
    _no_null_or_non_finite(description)
    assert description["dof"] == robot.dof and len(description["joints"]) == robot.dof
    assert np.array_equal(description["tip_pose_at_zero"]["pose"], robot.forward(description["tip_pose_at_zero"]["q"]))
    frame_names = [f["name"] for f in description["frames"]]
    assert robot.tip_frame in frame_names and all(n in frame_names for n in robot.joint_names)
    rebuilt = Robot.from_dh(description["dh"], tool=description["tool"], base=description["base"])  # the table describes the robot
    for q in np.random.default_rng(0).uniform(-1, 1, (5, robot.dof)):
        assert np.abs(rebuilt.forward(q) - robot.forward(q)).max() < 1e-12


def test_absent_limits_are_left_out_of_the_description():
    rpr = catalogue_robot("rpr-planar").describe()["joints"]
    assert rpr[1]["position"] == {"min": 0.0}  # q2 >= 0, no upper bound
    assert "position" not in rpr[0] and "velocity" not in rpr[0]
    panda = catalogue_robot("panda").describe()["joints"][3]
    assert panda == {
        "name": "panda_joint4",
        "type": "revolute",
        "position": {"min": -3.0718, "max": -0.0698},
        "velocity": 2.175,
        "acceleration": 12.5,
        "jerk": 6250.0,
    }


# ---------- bad input ----------


def test_unknown_robot_name_lists_the_catalogue():
    for spec in ("kuka", {"name": "kuka"}):
        with pytest.raises(InvalidProblem) as caught:
            robot_from_spec(spec)
        assert "'kuka' is not in the catalogue" in caught.value.message
        assert all(name in caught.value.message for name in CATALOGUE)
        assert caught.value.errors[0]["loc"] == ("robot",)


def _error(spec) -> InvalidProblem:
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec(spec)
    return caught.value


ROW = {"type": "revolute", "a": 0.5}


@pytest.mark.parametrize(
    ("rows", "loc", "words"),
    [
        (
            [{"type": "revolute", "lenght": 0.5}],
            ("robot", "dh", "joints", 0, "lenght"),
            "'lenght' is not a field of a DH row; its fields are type, name, a, alpha",
        ),
        ([ROW, {"a": 0.5}], ("robot", "dh", "joints", 1, "type"), "every DH row needs a type"),
        ([{"type": "helical"}], ("robot", "dh", "joints", 0, "type"), "'helical' is not a joint type"),
        ([{"type": "revolute", "theta": 0.3}], ("robot", "dh", "joints", 0), "give its constant part as offset"),
        ([{"type": "prismatic", "d": 0.3}], ("robot", "dh", "joints", 0), "a prismatic row's d is its joint variable"),
        ([{"type": "revolute", "position": [1.0, -1.0]}], ("robot", "dh", "joints", 0), "min must be below max"),
        ([{"type": "revolute", "a": "long"}], ("robot", "dh", "joints", 0, "a"), ""),
        ([{"type": "revolute", "velocity": -1.0}], ("robot", "dh", "joints", 0, "velocity"), "greater than 0"),
        ([], ("robot", "dh", "joints"), "at least 1"),
        ([ROW] * (MAX_ROBOT_JOINTS + 1), ("robot", "dh", "joints"), f"at most {MAX_ROBOT_JOINTS}"),
    ],
)
def test_bad_dh_rows_name_the_field_and_the_rule(rows, loc, words):
    error = _error({"dh": {"convention": "standard", "joints": rows}})
    assert any(tuple(e["loc"]) == loc for e in error.errors), error.errors
    assert words in error.message


def test_bad_dh_table_fields():
    assert "'craig' is not a DH convention" in _error({"dh": {"convention": "craig", "joints": [ROW]}}).message
    assert "rotation matrix" in _error({"dh": {"joints": [ROW]}, "tool": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}).message
    assert "give one orientation" in _error({"dh": {"joints": [ROW]}, "tool": {"rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]}}).message
    assert "unit norm" in _error({"dh": {"joints": [ROW]}, "tool": {"quaternion": [0, 0, 0, 2]}}).message
    assert "joint names must be unique" in _error({"dh": {"joints": [{**ROW, "name": "j"}, {**ROW, "name": "j"}]}}).message
    assert "a robot is" in _error(42).message and "a robot is" in _error({"links": []}).message


TWO_LINK_URDF = """<robot name="two_link">
  <link name="base"/><link name="upper"/><link name="lower"/><link name="hand"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="4"/></joint>
  <joint name="wrist" type="fixed"><parent link="lower"/><child link="hand"/><origin xyz="0.3 0 0"/></joint>
</robot>"""


def test_a_urdf_robot_takes_its_limits_and_tip():
    robot = robot_from_spec({"urdf": TWO_LINK_URDF, "tip": "hand"})
    assert robot.dof == 2 and robot.planar and robot.joint_names == ["shoulder", "elbow"]
    assert robot.position_limits.tolist() == [[-2, 2], [-2.5, 2.5]] and robot.velocity_limits.tolist() == [3, 4]
    q1, q2 = 0.4, -0.9
    assert robot.forward([q1, q2])[:2, 3] == pytest.approx(
        [0.4 * math.cos(q1) + 0.3 * math.cos(q1 + q2), 0.4 * math.sin(q1) + 0.3 * math.sin(q1 + q2)], abs=1e-14
    )


@pytest.mark.parametrize(
    ("urdf", "tip", "words", "loc"),
    [
        ("<robot name='x'><link name='a'/>", "a", "not well-formed XML", ("robot", "urdf")),
        ("<model><link name='a'/></model>", "a", "the root element is <model>", ("robot", "urdf")),
        ("<robot name='x'/>", "a", "has no <link>", ("robot", "urdf")),
        (TWO_LINK_URDF, "gripper", "'gripper' is not a frame of the URDF; its frames are", ("robot", "tip")),
        (TWO_LINK_URDF, "base", "is not moved by any joint", ("robot", "tip")),
        (TWO_LINK_URDF.replace('type="revolute"', 'type="continuous"', 1), "hand", "continuous", ("robot", "urdf")),
        (
            TWO_LINK_URDF.replace('<child link="upper"/>', '<child link="nowhere"/>'),
            "hand",
            "names child link 'nowhere', which is not a link of the URDF",
            ("robot", "urdf"),
        ),
    ],
)
def test_bad_urdf_is_a_typed_error(urdf, tip, words, loc):
    error = _error({"urdf": urdf, "tip": tip})
    assert words in error.message and tuple(error.errors[0]["loc"]) == loc
    if "frames are" in words:
        assert "hand" in error.message and "elbow" in error.message


def test_joint_count_mismatch_names_the_robot_and_its_joint_count():
    robot = catalogue_robot("ur5e")
    for call in (robot.forward, robot.jacobian, robot.singular_values):
        with pytest.raises(InvalidProblem, match=r"has shape \(7,\) but ur5e has 6 joints: give 6 numbers"):
            call(np.zeros(7))
    with pytest.raises(InvalidProblem, match=r"dq has shape \(5,\)"):
        robot.jacobian_derivative(np.zeros(6), np.zeros(5))
    with pytest.raises(InvalidProblem, match=r"q\[2\] = nan"):
        robot.forward([0, 0, math.nan, 0, 0, 0])


def test_parse_robot_spec_accepts_every_form():
    assert parse_robot_spec("panda") == "panda"
    assert parse_robot_spec({"name": "panda"}).name == "panda"
    assert parse_robot_spec({"dh": {"joints": [ROW]}}).dh.convention == "standard"
    assert parse_robot_spec({"urdf": TWO_LINK_URDF, "tip": "hand"}).tip == "hand"


# ---------- the CLI: planner robots [NAME] ----------


def test_cli_lists_the_catalogue_and_prints_a_table(capsys):
    from planner.cli import main

    assert main(["robots"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert len(listing) == 1 + len(CATALOGUE)
    assert any(line.startswith("panda") and " 7  RRRRRRR   modified" in line for line in listing)
    assert main(["robots", "ur5e"]) == 0
    out = capsys.readouterr().out
    assert "DH table (standard; q is the joint variable):" in out
    assert "  elbow_joint          revolute      -0.3922            0           0            q" in out  # a3 = -0.3922 m
    assert "  shoulder_pan_joint      [-6.28319, 6.28319]         pi             -         -" in out  # +-360 deg, 180 deg/s, no acceleration
    assert main(["robots", "rpr-planar"]) == 0
    out = capsys.readouterr().out
    assert "  q2     prismatic           0        -pi/2           q            0" in out and "  q2                   [0, inf]" in out
    assert main(["robots", "panda", "--json"]) == 0
    served = json.loads(capsys.readouterr().out)
    assert served["joints"][3]["position"] == {"min": -3.0718, "max": -0.0698} and served["title"] == CATALOGUE["panda"]["title"]
    assert main(["robots", "--json"]) == 0
    assert [r["name"] for r in json.loads(capsys.readouterr().out)] == list(CATALOGUE)
    assert main(["robots", "kuka"]) == 2
    assert "'kuka' is not in the catalogue: give one of 3r-planar, panda" in capsys.readouterr().err


def test_urdf_joints_off_the_tip_chain_are_locked():
    """A finger on another branch does not move the tip: the model keeps the two arm joints only."""
    finger = (
        '<link name="finger"/><joint name="finger_joint" type="prismatic"><parent link="lower"/><child link="finger"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="0.1"/></joint></robot>'
    )
    robot = robot_from_spec({"urdf": TWO_LINK_URDF.replace("</robot>", finger), "tip": "hand"})
    assert robot.dof == 2 and robot.joint_names == ["shoulder", "elbow"]
    to_finger = robot_from_spec({"urdf": TWO_LINK_URDF.replace("</robot>", finger), "tip": "finger"})
    assert to_finger.joint_names == ["shoulder", "elbow", "finger_joint"] and to_finger.joint_types == ["revolute", "revolute", "prismatic"]
    assert to_finger.position_limits[2].tolist() == [0.0, 0.04]


def test_dh_names_must_not_collide_with_the_tip_or_the_dh_frames():
    assert "must differ" in _error({"dh": {"joints": [{**ROW, "name": "tool"}]}}).message
    assert "must differ" in _error({"dh": {"joints": [ROW]}, "tip": "dh_frame_1"}).message
    robot = robot_from_spec({"dh": {"joints": [ROW, ROW]}, "tip": "pen"})
    assert robot.tip_frame == "pen" and robot.joint_names == ["joint_1", "joint_2"]
