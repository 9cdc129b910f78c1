"""Every worked problem in ``problems/`` reproduces its expected values, through the HTTP endpoint and the library."""

from __future__ import annotations

import copy
import json
from importlib import resources

import pytest

import planner
import problems
from planner.min_time import min_time

LIBRARY = problems.all_problems()
NAMES = sorted(LIBRARY)
CALLS = {"/v1/plan": planner.plan, "/v1/min-time": min_time, "/v1/task-plan": lambda body: planner.task_plan(body).response()}


def failures(problem: dict, response: dict) -> list[str]:
    return [str(c) for c in problems.check_all(problem, response) if not c.ok]


@pytest.mark.parametrize("name", NAMES)
def test_problem_reproduces_expected_through_its_endpoint(client, name):
    problem = LIBRARY[name]
    response = client.post(problem["endpoint"], json=problem["body"])
    assert response.status_code == 200, response.text
    assert failures(problem, response.json()) == []


@pytest.mark.parametrize("name", NAMES)
def test_problem_reproduces_expected_through_the_library(name):
    problem = LIBRARY[name]
    body = copy.deepcopy(problem["body"])
    assert failures(problem, CALLS[problem["endpoint"]](body)) == []
    assert body == problem["body"], "the library must not modify the body"


def test_library_holds_the_issue_problems():
    required = {
        "seed-000-four-three-four",
        "seed-000-four-three-four-t1-1",
        "seed-000-four-three-four-degenerate",
        "seed-001-spline-bounds",
        "seed-001-spline-scaled",
        "seed-003-rp-quintic",
        "seed-002-timing-law",
        "seed-004-pr-via-point",
        "min-time-seed-001",
        "min-time-seed-003",
        "panda-pick-and-place",
    }
    assert required <= set(NAMES)
    panda = LIBRARY["panda-pick-and-place"]
    assert len(panda["body"]["positions"][0]) == 7 and "Franka" in panda["source"]


@pytest.mark.parametrize("name", NAMES)
def test_file_is_well_formed(name):
    problem = LIBRARY[name]
    assert problems.is_slug(name) and problem["endpoint"] in problems.ENDPOINTS
    assert problem["expected"], "a problem without expected values checks nothing"
    assert all(item.get("tolerance", 0) >= 0 for item in problem["expected"])
    raw = resources.files("problems").joinpath(f"{name}.json").read_text(encoding="utf-8")
    assert json.loads(raw) == problem


def test_a_wrong_expected_value_is_reported_not_passed():
    problem = copy.deepcopy(LIBRARY["seed-001-spline-bounds"])
    problem["expected"] = [{"path": "time_scaling.factor", "value": 1.3, "tolerance": 1e-3}, {"path": "no.such.path", "min": 0}]
    checks = problems.check_all(problem, planner.plan(problem["body"]))
    assert [c.ok for c in checks] == [False, False]
    assert "got 1.232446" in str(checks[0]) and "absent" in str(checks[1])


@pytest.mark.parametrize("name", ["../seed-001-spline-bounds", "Seed-001-spline-bounds", "seed--001", "-x", "a" * 81, "", "seed 001"])
def test_get_refuses_anything_but_a_plain_slug(name):
    assert problems.get(name) is None
