"""One orientation vocabulary: a robot's base / tool and a task path's pose accept the same words (quaternion, matrix or
rotation, euler with sequence, rpy) and follow one quaternion rule; DH tip names in the user's terms (issue 23, item 13)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from pydantic import ValidationError

from planner.errors import InvalidProblem
from planner.robots import pose_matrix, robot_from_spec
from planner.robots.orientation import QUATERNION_TOLERANCE, RPY_SEQUENCE, unit_quaternion
from planner.robots.schema import PoseParts
from planner.task.schema import Orientation

ROLL, PITCH, YAW = 0.3, -0.7, 1.2
RPY = pin.rpy.rpyToMatrix(ROLL, PITCH, YAW)
"""URDF's fixed-axis angles, by Pinocchio: the reference both vocabularies must reproduce."""
QUATERNION = pin.Quaternion(RPY).coeffs().tolist()  # [x, y, z, w]
WORDS = {
    "rpy": {"rpy": [ROLL, PITCH, YAW]},
    "quaternion": {"quaternion": QUATERNION},
    "matrix": {"matrix": RPY.tolist()},
    "rotation": {"rotation": RPY.tolist()},
    "euler xyz (extrinsic)": {"euler": [ROLL, PITCH, YAW], "sequence": "xyz"},
    "euler ZYX (intrinsic)": {"euler": [YAW, PITCH, ROLL], "sequence": "ZYX"},
    "euler degrees": {"euler": [math.degrees(ROLL), math.degrees(PITCH), math.degrees(YAW)], "sequence": "xyz", "degrees": True},
}


@pytest.mark.parametrize("word", WORDS)
def test_robot_poses_and_task_poses_accept_the_same_words_with_the_same_meaning(word):
    tool = pose_matrix(PoseParts.model_validate({"position": [0.1, 0, 0], **WORDS[word]}))
    assert np.abs(tool[:3, :3] - RPY).max() < 1e-12 and tool[:3, 3].tolist() == [0.1, 0, 0]
    assert np.abs(Orientation.model_validate(WORDS[word]).rotation - RPY).max() < 1e-12


def test_rpy_is_euler_about_the_fixed_axes_xyz():
    assert RPY_SEQUENCE == "xyz"
    assert np.abs(Orientation.model_validate({"euler": [ROLL, PITCH, YAW], "sequence": RPY_SEQUENCE}).rotation - RPY).max() < 1e-15


def test_a_dh_tool_takes_the_task_words():
    row = {"type": "revolute", "a": 1.0}
    by_rpy = robot_from_spec({"dh": {"joints": [row]}, "tool": {"position": [0, 0, 0.2], "rpy": [ROLL, PITCH, YAW]}})
    by_euler = robot_from_spec({"dh": {"joints": [row]}, "tool": {"position": [0, 0, 0.2], "euler": [YAW, PITCH, ROLL], "sequence": "ZYX"}})
    by_matrix = robot_from_spec({"dh": {"joints": [row]}, "tool": {"position": [0, 0, 0.2], "matrix": RPY.tolist()}})
    for robot in (by_euler, by_matrix):
        assert np.abs(robot.forward([0.4]) - by_rpy.forward([0.4])).max() < 1e-12


@pytest.mark.parametrize("quaternion", [[0, 0, 0, 0.001], [0, 0, 0, 2], [1, 1, 0, 0], [0, 0, 0, 1 + 2 * QUATERNION_TOLERANCE]])
def test_both_refuse_a_quaternion_beyond_the_tolerance(quaternion):
    """The original task pose normalized [0, 0, 0, 0.001] while a robot tool refused it."""
    words = f"quaternion [x, y, z, w] must have unit norm (within {QUATERNION_TOLERANCE:g})"
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"dh": {"joints": [{"type": "revolute"}]}, "tool": {"quaternion": quaternion}})
    assert caught.value.errors[0]["loc"] == ("robot", "tool") and caught.value.errors[0]["type"] == "pose_quaternion"
    assert caught.value.message.startswith(f"robot.tool: {words}, got norm {np.linalg.norm(quaternion):.9g}: divide it by its norm")
    with pytest.raises(ValidationError, match=r"must have unit norm \(within"):
        Orientation.model_validate({"quaternion": quaternion})


def test_both_normalize_a_quaternion_within_the_tolerance():
    """[0.7071, 0, 0, 0.7071] (4 printed digits, norm 0.99999) was refused as a robot tool (rule 1e-6) and accepted by a pose."""
    printed = [0.7071, 0, 0, 0.7071]
    half_turn_about_x = pin.utils.rotate("x", math.pi / 2)
    tool = pose_matrix(PoseParts.model_validate({"quaternion": printed}))
    assert np.abs(tool[:3, :3] - half_turn_about_x).max() < 1e-12
    assert np.abs(Orientation.model_validate({"quaternion": printed}).rotation - half_turn_about_x).max() < 1e-12
    assert np.linalg.norm(unit_quaternion([0, 0, 0, 1 + QUATERNION_TOLERANCE / 2])) == pytest.approx(1.0, abs=1e-15)


def test_two_words_at_once_are_refused_by_both():
    with pytest.raises(ValidationError, match="give one orientation"):
        PoseParts.model_validate({"rpy": [0, 0, 0], "matrix": np.eye(3).tolist()})
    with pytest.raises(ValidationError, match="exactly one of quaternion, matrix"):
        Orientation.model_validate({"rpy": [0, 0, 0], "rotation": np.eye(3).tolist()})
    with pytest.raises(ValidationError, match="euler angles need their axis sequence"):
        PoseParts.model_validate({"euler": [0, 0, 0]})
    with pytest.raises(ValidationError, match="repeats an axis"):
        PoseParts.model_validate({"euler": [0, 0, 0], "sequence": "xxy"})


def test_a_task_orientation_dumps_and_reads_back_its_rotation_word():
    given = Orientation.model_validate({"rotation": RPY.tolist()})
    assert Orientation.model_validate(given.model_dump(exclude_unset=True)).rotation.tolist() == given.rotation.tolist()


# ---------- item 13: the DH tip in the user's terms ----------


def test_a_dh_tip_named_universe_is_refused_in_the_users_terms():
    """The original answered with Pinocchio's "Several frames match the filter - please specify the FrameType"."""
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"dh": {"joints": [{"type": "revolute", "a": 1.0}]}, "tip": "universe"})
    assert tuple(caught.value.errors[0]["loc"]) == ("robot", "tip")
    assert caught.value.message.startswith("robot.tip 'universe' is the world frame's name, which no joint moves: name the tip frame otherwise")
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"dh": {"joints": [{"type": "revolute", "name": "universe"}]}})
    assert (
        tuple(caught.value.errors[0]["loc"]) == ("robot", "dh", "joints")
        and "joint name 'universe' is the world frame's name" in caught.value.message
    )
