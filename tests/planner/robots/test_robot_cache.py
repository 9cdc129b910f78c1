"""Robots built from a spec are cached per process by the sha256 of the canonical spec (``planner.robots.catalogue``):
one build per content, however often a body is validated and solved; and where URDF builds are deferred (the HTTP
server process) a URDF spec is validated for its shape only and never built."""

from __future__ import annotations

import math

import pytest

import planner
from planner.batch import run_chunk
from planner.robots import URDFBuildRefused, robot_cache_info, robot_from_spec, urdf_builds_deferred
from planner.robots.catalogue import ROBOT_CACHE_SIZE, robot_cache_clear, spec_key
from planner.robots.schema import parse_robot_spec
from tests.planner.robots.test_catalogue import TWO_LINK_URDF

URDF = {"urdf": TWO_LINK_URDF, "tip": "hand"}
TWO_JOINT_QUINTIC = {"method": "quintic", "times": [0, 1], "start": {"position": [0, 0]}, "goal": {"position": [1, 1]}, "samples": 5}


@pytest.fixture(autouse=True)
def empty_cache():
    robot_cache_clear()
    yield
    robot_cache_clear()


def test_the_same_urdf_is_built_once_and_a_changed_one_again():
    first = robot_from_spec(URDF)
    second = robot_from_spec(dict(URDF))
    assert robot_cache_info() == {"dh_builds": 0, "urdf_builds": 1, "hits": 1, "size": 1, "max_size": ROBOT_CACHE_SIZE}
    # each caller gets its own Pinocchio workspace on the shared model (one Robot per thread)
    assert first.model is second.model and first.data is not second.data
    assert second.velocity_limits.tolist() == [3, 4] and second.dof == 2
    robot_from_spec({**URDF, "tip": "lower"})  # another tip is another robot
    robot_from_spec({**URDF, "name": "renamed"})
    assert robot_cache_info()["urdf_builds"] == 3
    assert spec_key(parse_robot_spec(URDF)) == spec_key(parse_robot_spec(dict(URDF)))
    assert spec_key(parse_robot_spec(URDF)) != spec_key(parse_robot_spec({**URDF, "tip": "lower"}))


def test_a_plan_builds_its_robot_once_validation_and_report_included():
    """planner.plan validates (robot limits merged) and then reports the task space (the robot again): one build."""
    answer = planner.plan({**TWO_JOINT_QUINTIC, "robot": URDF})
    assert answer["limits_check"]["sources"] == {"velocity": "robot", "position": "robot"}
    hand = answer["task_space"]["position"][-1]  # q = (1, 1): the hand at 0.4 (cos 1, sin 1) + 0.3 (cos 2, sin 2)
    assert hand[:2] == pytest.approx([0.4 * math.cos(1) + 0.3 * math.cos(2), 0.4 * math.sin(1) + 0.3 * math.sin(2)], abs=1e-12)
    info = robot_cache_info()
    assert info["urdf_builds"] == 1 and info["hits"] >= 1


def test_the_same_urdf_in_many_batch_items_is_parsed_once():
    """What a solver worker runs for POST /v1/batch: 40 items with one URDF string, one Pinocchio build."""
    items = [(i, {**TWO_JOINT_QUINTIC, "goal": {"position": [1, 0.01 * i]}, "robot": URDF}) for i in range(40)]
    output = run_chunk("plan", ("dof", "limits_check"), items)
    assert output.statuses == {"ok": 40}
    info = robot_cache_info()
    assert info["urdf_builds"] == 1 and info["hits"] >= 79  # validation and report of every item after the first build


def test_dh_robots_are_cached_too_and_the_cache_is_bounded():
    rows = [{"type": "revolute", "a": 1.0}, {"type": "revolute", "a": 0.5}]
    for i in range(ROBOT_CACHE_SIZE + 5):
        robot_from_spec({"dh": {"joints": rows}, "name": f"arm{i}"})
    robot_from_spec({"dh": {"joints": rows}, "name": f"arm{ROBOT_CACHE_SIZE + 4}"})  # the last one: still cached
    info = robot_cache_info()
    assert info["dh_builds"] == ROBOT_CACHE_SIZE + 5 and info["hits"] == 1 and info["size"] == ROBOT_CACHE_SIZE
    robot_from_spec({"dh": {"joints": rows}, "name": "arm0"})  # the oldest was evicted: built again
    assert robot_cache_info()["dh_builds"] == ROBOT_CACHE_SIZE + 6


def test_a_failed_build_is_not_cached():
    with pytest.raises(planner.InvalidProblem, match="gripper"):
        robot_from_spec({**URDF, "tip": "gripper"})
    with pytest.raises(planner.InvalidProblem, match="gripper"):
        robot_from_spec({**URDF, "tip": "gripper"})
    assert robot_cache_info()["size"] == 0


def test_where_urdf_builds_are_deferred_the_spec_is_validated_but_never_built():
    with urdf_builds_deferred():
        with pytest.raises(URDFBuildRefused):
            robot_from_spec(URDF)
        pending = planner.parse_problem({**TWO_JOINT_QUINTIC, "robot": URDF})
        # the robot's limits are not merged (nor its joint count checked) until the body is validated again in a worker
        assert pending.robot_pending and pending.limit_arrays == {} and pending.limit_sources is None
        three_joints = planner.parse_problem({**TWO_JOINT_QUINTIC, "start": {"position": [0] * 3}, "goal": {"position": [1] * 3}, "robot": URDF})
        assert three_joints.robot_pending
        catalogue = planner.parse_problem({**TWO_JOINT_QUINTIC, "robot": "rp-planar"})  # a catalogue robot is built here as before
        assert not catalogue.robot_pending and catalogue.limit_sources["velocity"] == "robot"
        with pytest.raises(planner.InvalidProblem, match="at most"):  # the spec's size cap still applies here
            planner.parse_problem({**TWO_JOINT_QUINTIC, "robot": {"urdf": " " * (planner.caps.CAPS.max_urdf_chars + 1), "tip": "a"}})
    assert robot_cache_info()["urdf_builds"] == 0
    resolved = planner.parse_problem({**TWO_JOINT_QUINTIC, "robot": URDF})  # outside: the library resolves it at validation
    assert not resolved.robot_pending and resolved.limit_sources == {"velocity": "robot", "position": "robot"}
    with pytest.raises(planner.InvalidProblem, match="has 2 joints but the problem has 3"):
        planner.parse_problem({**TWO_JOINT_QUINTIC, "start": {"position": [0] * 3}, "goal": {"position": [1] * 3}, "robot": URDF})
