"""The JSON of POST /v1/task-plan is the one of the start of the restructuring round (commit 163b927), key for key.

``reference_responses.json`` holds, per case, the body and the response the code of 163b927 gave it: a DH arm
(pointwise with body position limits, task limits and the applied time scaling; joint_spline cubic with applied
scaling), a URDF arm (pointwise planar_position; joint_spline via_points), a catalogue pose line and a planar line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from planner.task import task_plan

REFERENCE = json.loads((Path(__file__).parent / "reference_responses.json").read_text())
VARYING = {"solve_time_s"}
"""Keys whose value is a wall-clock measure: present in both, value not compared."""


def differences(reference, value, where: str = "") -> list[str]:
    """Where value differs from reference: keys, list lengths, types, numbers (relative and absolute 1e-12)."""
    if isinstance(reference, dict):
        if not isinstance(value, dict) or list(reference) != list(value):
            return [f"{where}: keys {list(reference)} != {list(value) if isinstance(value, dict) else type(value).__name__}"]
        return [d for key in reference if key not in VARYING for d in differences(reference[key], value[key], f"{where}/{key}")]
    if isinstance(reference, list):
        if not isinstance(value, list) or len(reference) != len(value):
            return [f"{where}: a list of {len(reference)} != {value if not isinstance(value, list) else len(value)}"]
        return [d for i, (r, v) in enumerate(zip(reference, value)) for d in differences(r, v, f"{where}/{i}")]
    if isinstance(reference, float) and isinstance(value, float) and not isinstance(reference, bool):
        return [] if math.isclose(reference, value, rel_tol=1e-12, abs_tol=1e-12) else [f"{where}: {reference!r} != {value!r}"]
    if type(reference) is not type(value) or reference != value:
        return [f"{where}: {reference!r} != {value!r}"]
    return []


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_the_task_plan_response_is_the_one_of_the_round_start(name):
    case = REFERENCE[name]
    response = json.loads(json.dumps(task_plan(case["body"]).response()))  # the wire's types (tuples as lists)
    assert differences(case["response"], response) == []


def test_the_comparison_sees_a_changed_number_and_a_missing_key():
    response = REFERENCE["urdf_pointwise"]["response"]
    changed = json.loads(json.dumps(response))
    changed["samples"]["position"][3][1] *= 1 + 1e-9
    del changed["task_error"]["time"]
    found = differences(response, changed)
    assert len(found) == 2 and "/samples/position/3/1" in found[0] and "/task_error: keys" in found[1]
