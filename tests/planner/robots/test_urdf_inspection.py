"""URDF checks before Pinocchio (``planner.robots.urdf.inspect_urdf``): caps on size, links and depth, the tree's shape,
the tip, mimic joints, axes, numbers; position bounds that keep their sign; Pinocchio reads only the checked document."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner.caps import CAPS, Caps
from planner.errors import InvalidProblem
from planner.robots import robot_from_spec
from planner.robots.urdf import MAX_URDF_DEPTH, MAX_URDF_LINKS, inspect_urdf

REPOSITORY = Path(__file__).resolve().parents[3]
LIMIT = '<limit lower="-2" upper="2" effort="1" velocity="3"/>'


def joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "") -> str:
    body = LIMIT if kind in ("revolute", "prismatic") else ""
    return f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{extra}{body}</joint>'


def robot(links: list[str], joints: list[str], name: str = "r") -> str:
    return f'<robot name="{name}">' + "".join(f'<link name="{link}"/>' for link in links) + "".join(joints) + "</robot>"


TWO_JOINTS = robot(
    ["base", "upper", "hand"],
    [
        joint("shoulder", "base", "upper", extra='<axis xyz="0 0 1"/>'),
        joint("elbow", "upper", "hand", extra='<origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>'),
    ],
)


def fixed_chain(count: int) -> str:
    """The issue's body: ``count`` fixed joints a{i} -> a{i+1}, then one revolute joint to the tip link."""
    links = [f"a{i}" for i in range(count + 1)] + ["tip"]
    joints = [joint(f"j{i}", f"a{i}", f"a{i + 1}", "fixed") for i in range(count)] + [joint("move", f"a{count}", "tip")]
    return robot(links, joints)


def refused(text: str, tip: str | None, loc: tuple = ("robot", "urdf")) -> str:
    with pytest.raises(InvalidProblem) as caught:
        inspect_urdf(text, tip)
    assert tuple(caught.value.errors[0]["loc"]) == loc
    return caught.value.message


# ---------- caps: Pinocchio's parser recursion ----------


def test_a_chain_of_5000_fixed_joints_is_refused_before_pinocchio_sees_it():
    """In a subprocess: on the original code Pinocchio's parser overflows the stack (SIGSEGV) on this 566 KB body."""
    script = (
        "import sys; sys.path.insert(0, '.')\n"
        "from tests.planner.robots.test_urdf_inspection import fixed_chain\n"
        "from planner.errors import InvalidProblem\n"
        "from planner.robots import robot_from_spec\n"
        "text = fixed_chain(5000)\n"
        "assert 500_000 < len(text) < 700_000\n"
        "try:\n    robot_from_spec({'urdf': text, 'tip': 'tip'})\n"
        "except InvalidProblem as error:\n    print('refused', error.errors[0]['loc'], error.message)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=REPOSITORY)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("refused ('robot', 'urdf')")
    assert f"5002 links, above the cap of {MAX_URDF_LINKS} (PLANNER_MAX_URDF_LINKS)" in done.stdout


def test_the_depth_cap_is_far_below_the_depth_that_crashes_pinocchio():
    """A tree at the cap parses (a Robot of 1 joint); 3x the cap still parses in a 1 MB thread stack (measured: Pinocchio
    overflows an 8 MB stack near 3,750 fixed joints, a 1 MB one near 480), so the cap leaves a wide margin."""
    robot_at_cap = robot_from_spec({"urdf": fixed_chain(MAX_URDF_DEPTH - 1), "tip": "tip"})
    assert robot_at_cap.dof == 1 and inspect_urdf(fixed_chain(MAX_URDF_DEPTH - 1), "tip").depth == MAX_URDF_DEPTH
    assert f"{MAX_URDF_DEPTH + 1} joints deep, above the cap of {MAX_URDF_DEPTH} (PLANNER_MAX_URDF_DEPTH)" in refused(
        fixed_chain(MAX_URDF_DEPTH), "tip"
    )
    script = (
        "import sys, threading; sys.path.insert(0, '.')\n"
        "import pinocchio as pin\n"
        "from tests.planner.robots.test_urdf_inspection import fixed_chain\n"
        f"text = fixed_chain({3 * MAX_URDF_DEPTH})\n"
        "threading.stack_size(1 << 20)\n"
        "t = threading.Thread(target=lambda: print(pin.buildModelFromXML(text).nq)); t.start(); t.join()\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=REPOSITORY)
    assert done.returncode == 0 and done.stdout.strip() == "1", (done.returncode, done.stderr[-500:])


def test_more_links_than_the_cap_are_refused():
    links = ["root"] + [f"leaf{i}" for i in range(MAX_URDF_LINKS)]
    text = robot(links, [joint(f"j{i}", "root", f"leaf{i}", "fixed") for i in range(MAX_URDF_LINKS)])
    message = refused(text, None)
    assert f"{MAX_URDF_LINKS + 1} links, above the cap of {MAX_URDF_LINKS} (PLANNER_MAX_URDF_LINKS)" in message


def test_the_caps_are_settings_listed_by_the_service():
    from api.settings import Settings

    listed = {entry["env"]: entry["value"] for entry in Settings().limits()}
    assert listed["PLANNER_MAX_URDF_LINKS"] == CAPS.max_urdf_links == 1000
    assert listed["PLANNER_MAX_URDF_DEPTH"] == CAPS.max_urdf_depth == 128
    assert Caps(max_urdf_depth=40).max_urdf_depth == 40
    with pytest.raises(ValueError, match="PLANNER_MAX_URDF_DEPTH must be <= 1000"):
        Caps(max_urdf_depth=5000)


def test_a_doctype_or_entity_declaration_is_refused():
    laughs = '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]><robot name="&b;"><link name="a"/></robot>'
    assert "<!DOCTYPE> or <!ENTITY> declaration is not accepted" in refused(laughs, None)


# ---------- the tree ----------


@pytest.mark.parametrize(
    ("text", "tip", "words"),
    [
        (robot(["a", "b", "c"], [joint("j1", "a", "b"), joint("j2", "c", "b")]), "b", "link 'b' is the child of two joints ('j1' and 'j2')"),
        (robot(["a", "b", "c"], [joint("j1", "b", "c"), joint("j2", "c", "b")]), "c", "the joints form a cycle through link 'b'"),
        (robot(["a", "b", "c"], [joint("j1", "a", "b")]), "b", "2 root links (links no joint has as its child): a, c"),
        (robot(["a", "b"], [joint("j1", "a", "nowhere")]), "b", "joint 'j1' names child link 'nowhere', which is not a link of the URDF"),
        (robot(["a", "a"], []), "a", "link 'a' is declared twice"),
        (robot(["a", "b", "c"], [joint("j1", "a", "b"), joint("j1", "b", "c")]), "c", "joint 'j1' is declared twice"),
        (robot(["a", "b"], [joint("j1", "a", "b", "hinge")]), "b", "joint 'j1' has type 'hinge': give one of revolute, continuous"),
    ],
)
def test_a_urdf_that_is_not_one_tree_is_refused_in_the_users_terms(text, tip, words):
    message = refused(text, tip)
    assert words in message and "frame" not in message.lower() and "Pinocchio" not in message


def test_a_link_with_two_parents_no_longer_leaks_pinocchio_text():
    text = robot(["a", "b", "c"], [joint("j1", "a", "b"), joint("j2", "c", "b")])
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"urdf": text, "tip": "b"})
    assert "child of two joints" in caught.value.message and "Several frames" not in caught.value.message


# ---------- the tip ----------


def test_an_unknown_tip_lists_the_links_and_joints():
    message = refused(TWO_JOINTS, "gripper", ("robot", "tip"))
    assert message == "robot.tip: 'gripper' is not a frame of the URDF; its frames are base, upper, hand, shoulder, elbow"


@pytest.mark.parametrize(
    ("tip", "words"),
    [
        ("universe", "'universe' is the world frame, which no joint moves: give a link or joint after a movable joint"),
        ("base", "is not moved by any joint"),
    ],
)
def test_the_world_frame_or_the_root_as_tip_is_refused(tip, words):
    assert words in refused(TWO_JOINTS, tip, ("robot", "tip"))
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"urdf": TWO_JOINTS, "tip": tip})
    assert words in caught.value.message and "Several frames" not in caught.value.message


def test_a_link_and_its_parent_joint_may_share_a_name():
    """Pinocchio's frame lookup raised "Several frames match the filter"; the two frames coincide, so the link is the tip."""
    text = robot(["a", "b"], [joint("b", "a", "b", extra='<origin xyz="1 0 0"/><axis xyz="0 0 1"/>')])
    arm = robot_from_spec({"urdf": text, "tip": "b"})
    assert arm.dof == 1 and np.allclose(arm.forward([0.5])[:3, 3], [1, 0, 0])
    other = robot(["a", "b", "c"], [joint("b", "a", "c"), joint("j2", "c", "b", "fixed")])
    assert "'b' names both a link and a joint of the URDF (joint 'b' moves link 'c'): rename one" in refused(other, "b", ("robot", "tip"))


def test_a_joint_name_as_tip_moves_with_that_joint():
    inspection = inspect_urdf(TWO_JOINTS, "elbow")
    assert inspection.joint_names == ("shoulder", "elbow") and inspection.link_count == 3 and inspection.joint_count == 2 and inspection.depth == 2


# ---------- joints: mimic, axis, limits, numbers ----------


def test_a_mimic_joint_on_the_chain_is_refused_naming_it_and_its_leader():
    text = robot(["a", "b", "c"], [joint("j1", "a", "b"), joint("j2", "b", "c", extra='<mimic joint="j1" multiplier="2"/>')])
    message = refused(text, "c")
    assert "joint 'j2' on the way to the tip mimics joint 'j1' (<mimic>): mimic joints are not modelled" in message
    with pytest.raises(InvalidProblem):  # the original code built a 2-dof robot out of 1 real joint
        robot_from_spec({"urdf": text, "tip": "c"})


def test_a_mimic_follower_off_the_chain_is_locked_with_its_branch():
    fingers = [joint("finger_1", "hand", "f1", "prismatic"), joint("finger_2", "hand", "f2", "prismatic", '<mimic joint="finger_1"/>')]
    text = TWO_JOINTS.replace("</robot>", '<link name="f1"/><link name="f2"/>' + "".join(fingers) + "</robot>")
    inspection = inspect_urdf(text, "hand")
    assert inspection.joint_names == ("shoulder", "elbow") and inspection.locked == ("finger_1", "finger_2")
    assert inspection.followers == (("finger_2", "finger_1"),)
    assert robot_from_spec({"urdf": text, "tip": "hand"}).dof == 2
    unknown = text.replace('<mimic joint="finger_1"/>', '<mimic joint="thumb"/>')
    assert "joint 'finger_2' mimics 'thumb', which is not another joint of the URDF" in refused(unknown, "hand")


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        ('<axis xyz="0 0 0"/>', "joint 'j1' has axis 0.0 0.0 0.0, a zero vector that moves nothing"),
        ('<axis xyz="1e400 0 0"/>', "joint 'j1' <axis xyz> = '1e400' is out of range: give a finite number"),
        ('<axis xyz="1 0"/>', "joint 'j1' <axis xyz> = '1 0' must be 3 numbers"),
        ('<origin xyz="0 0 x"/>', "joint 'j1' <origin xyz> = 'x' is not a number"),
        ('<origin rpy="0 nan 0"/>', "joint 'j1' <origin rpy> = 'nan' is not a number"),
        ('<origin xyz="0x10 0 0"/>', "'0x10' is not a number"),
    ],
)
def test_a_zero_axis_or_a_malformed_number_is_refused(extra, words):
    assert words in refused(robot(["a", "b"], [joint("j1", "a", "b", extra=extra)]), "b")


def test_a_zero_axis_no_longer_builds_a_joint_that_moves_nothing():
    text = robot(["a", "b"], [joint("j1", "a", "b", extra='<axis xyz="0 0 0"/>')])
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"urdf": text, "tip": "b"})
    assert tuple(caught.value.errors[0]["loc"]) == ("robot", "urdf") and "a zero vector that moves nothing" in caught.value.message


@pytest.mark.parametrize(
    ("limit", "words"),
    [
        ("", "joint 'j1' is revolute but has no <limit>"),
        ('<limit lower="1" upper="-1" effort="1" velocity="1"/>', "<limit> has lower 1 above upper -1: give lower <= upper"),
        ('<limit lower="-1" upper="1" effort="1"/>', "joint 'j1' <limit velocity> is missing: give a number"),
        ('<limit lower="-1" upper="1" effort="1" velocity="-2"/>', "<limit velocity> = -2 is negative"),
        ('<limit lower="-1" upper="1e2x" effort="1" velocity="1"/>', "<limit upper> = '1e2x' is not a number"),
    ],
)
def test_a_missing_or_malformed_limit_is_refused(limit, words):
    text = (
        f'<robot name="r"><link name="a"/><link name="b"/><joint name="j1" type="revolute"><parent link="a"/><child link="b"/>{limit}</joint></robot>'
    )
    assert words in refused(text, "b")


def one_slider(lower: str) -> str:
    return robot(
        ["base", "slider"],
        [
            '<joint name="slide" type="prismatic"><parent link="base"/><child link="slider"/><origin xyz="0 0 0.5"/><axis xyz="1 0 0"/>'
            f'<limit lower="{lower}" upper="1" effort="1" velocity="2"/></joint>'
        ],
    )


@pytest.mark.parametrize("lower", ["-1e308", "-1e400", "-1.7976931348623157e308"])
def test_a_huge_negative_bound_is_unbounded_below_not_plus_infinity(lower):
    """The original _limit() turned -1e308 into +inf: bounds [inf, 1], so every position violated them."""
    assert inspect_urdf(one_slider(lower), "slider").position_limits == ((-math.inf, 1.0),)
    slider = robot_from_spec({"urdf": one_slider(lower), "tip": "slider"})
    assert slider.position_limits.tolist() == [[-math.inf, 1.0]] and slider.velocity_limits.tolist() == [2.0]
    assert slider.within_limits(np.array([-50.0])) and not slider.within_limits(np.array([1.5]))


def test_a_pinocchio_model_bound_keeps_its_sign():
    from planner.robots.model import _limit

    assert [_limit(v) for v in (-1e308, -1.7976931348623157e308, 1e300, -2.5)] == [-math.inf, -math.inf, math.inf, -2.5]


def gantry(lower: str) -> str:
    """Three prismatic joints along x, y, z (q = the tip's position); the x joint's lower bound is ``lower``."""
    axes = ("1 0 0", "0 1 0", "0 0 1")
    joints = [
        f'<joint name="{axis}" type="prismatic"><parent link="{parent}"/><child link="{child}"/><axis xyz="{xyz}"/>'
        f'<limit lower="{lower if axis == "x" else -1}" upper="1" effort="1" velocity="2"/></joint>'
        for axis, parent, child, xyz in zip("xyz", ["base", "cx", "cy"], ["cx", "cy", "tip"], axes)
    ]
    return robot(["base", "cx", "cy", "tip"], joints)


def test_a_huge_negative_bound_gives_no_false_violation_on_plan_nor_unreachable_on_task_plan():
    spec = {"urdf": one_slider("-1e308"), "tip": "slider"}
    plan = planner.plan({"method": "cubic_spline", "times": [0, 1, 2], "positions": [[-0.5], [0.5], [0.2]], "robot": spec})
    assert plan["limits_check"]["violations"] == [] and plan["limits_check"]["satisfied"] is True
    body = {
        "robot": {"urdf": gantry("-1e308"), "tip": "tip"},
        "task_space": "position",
        "path": {"type": "line", "start": [-0.8, 0.2, 0.5], "goal": [0.8, 0.2, 0.5]},
        "timing": {"duration": 2},
        "initial_configuration": [0.0, 0.0, 0.0],
        "samples": 5,
    }
    moved = planner.task_plan(body)
    tau = np.linspace(0, 1, 5)
    assert np.abs(moved.joints.position[:, 0] - (-0.8 + 1.6 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5))).max() < 1e-9  # q_x = x, quintic
    assert np.abs(moved.joints.position[:, 1:] - [0.2, 0.5]).max() < 1e-9


# ---------- what Pinocchio reads ----------


def test_pinocchio_reads_only_the_rebuilt_document_with_the_same_kinematics(monkeypatch):
    decorated = TWO_JOINTS.replace('<link name="upper"/>', '<link name="upper"><visual><geometry><box size="1 1 1"/></geometry></visual></link>')
    decorated = decorated.replace('<robot name="r">', '<robot name="r"><!-- a comment --><material name="grey"/>')
    seen = []
    original = pin.buildModelFromXML
    monkeypatch.setattr(pin, "buildModelFromXML", lambda text, *args: seen.append(text) or original(text, *args))
    arm = robot_from_spec({"urdf": decorated, "tip": "hand"})
    assert seen == [inspect_urdf(decorated, "hand").pinocchio_urdf()] and "visual" not in seen[0] and "comment" not in seen[0]
    reference = original(decorated)
    data = reference.createData()
    for q in ([0.3, -1.2], [1.9, 0.4]):
        pin.framesForwardKinematics(reference, data, np.array(q))
        assert np.abs(arm.forward(q) - data.oMf[reference.getFrameId("hand", pin.FrameType.BODY)].homogeneous).max() < 1e-15
