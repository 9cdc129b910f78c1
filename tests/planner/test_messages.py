"""planner.messages: the validation messages the library and the service share (issue 12)."""

from __future__ import annotations

import json
from typing import get_args

import pytest

import planner
from planner.families import PlanProblem
from planner.messages import MAX_MESSAGE_CHARS, bounded_text, clear_errors, families
from planner.min_time.schema import _ADAPTER as MIN_TIME_ADAPTER
from planner.min_time.schema import MinTimeRequest
from planner.plan import _ADAPTER as PLAN_ADAPTER

SPLINE = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0]}
METHODS = "'four_three_four', 'cubic_spline', 'quintic', 'via_points', 'trapezoidal' or 'double_s'"


def union_members(union) -> dict:
    return {get_args(m.model_fields["method"].annotation)[0]: m for m in get_args(get_args(union)[0])}


@pytest.mark.parametrize(
    "source, union",
    [
        (PlanProblem, PlanProblem),
        (PLAN_ADAPTER, PlanProblem),
        (MinTimeRequest, MinTimeRequest),
        (MIN_TIME_ADAPTER, MinTimeRequest),
    ],
)
def test_families_are_the_union_members(source, union):
    assert families(source) == union_members(union)


def test_bounded_text_cuts_with_a_note_and_is_idempotent():
    text = "x" * 5_000
    once = bounded_text(text, 100)
    assert once == "x" * 100 + "... (5000 characters, truncated)"
    assert bounded_text(once, 100) == once
    assert bounded_text("short", 100) == "short"


def test_bounded_text_writes_lone_surrogates_as_their_escape():
    shown = bounded_text("a\ud800b\udfffc \U0001f916")
    assert shown == "a\\ud800b\\udfffc \U0001f916"
    shown.encode("utf-8")  # strict


def test_a_message_quoting_a_huge_input_stays_bounded():
    (entry,) = clear_errors([{"loc": (), "msg": "...", "type": "union_tag_invalid", "input": {"method": "m" * 10**6}}], PlanProblem)
    assert len(entry["msg"]) < MAX_MESSAGE_CHARS
    assert entry["msg"].endswith(f"(1000000 characters, truncated)' is not a method: give one of {METHODS}")


def _error(body, call=planner.plan) -> planner.InvalidProblem:
    with pytest.raises(planner.InvalidProblem) as caught:
        call(body)
    return caught.value


@pytest.mark.parametrize(
    "body, loc, message",
    [
        pytest.param({"times": [0, 1], "positions": [0, 1]}, (), f"method is required: give one of {METHODS}", id="missing_method"),
        pytest.param({**SPLINE, "method": "bezier"}, (), f"method 'bezier' is not a method: give one of {METHODS}", id="unknown_method"),
        pytest.param(
            {**SPLINE, "enforce_limits": True},
            ("cubic_spline", "enforce_limits"),
            "'enforce_limits' is an option of method 'via_points', not of 'cubic_spline'",
            id="option_of_via_points",
        ),
        pytest.param(
            {**SPLINE, "toppra": {}},
            ("cubic_spline", "toppra"),
            "'toppra' is an option of a min-time request (POST /v1/min-time, planner.min_time), not of a plan",
            id="min_time_option",
        ),
        pytest.param(
            [SPLINE],
            (),
            'the body must be a JSON object such as {"method": "cubic_spline", "times": [...], "positions": [...]}, not a JSON array',
            id="not_an_object",
        ),
        pytest.param(
            {**SPLINE, "joint_names": ["\ud800"]},
            ("cubic_spline", "joint_names", 0),
            "strings and keys must be valid Unicode text: one here holds a lone surrogate (such as \\ud800), which UTF-8 cannot encode",
            id="lone_surrogate",
        ),
    ],
)
def test_the_library_says_what_the_service_says(body, loc, message):
    """``planner.plan(body)`` raises InvalidProblem with the same clear messages as the 422s."""
    error = _error(body)
    assert [(tuple(e["loc"]), e["msg"]) for e in error.errors] == [(loc, message)]
    assert message in error.message


def test_min_time_lists_its_own_fields():
    from planner.min_time import min_time

    error = _error({**SPLINE, "limits": {"velocity": 1}, "metods": ["toppra"]}, min_time)
    (entry,) = error.errors
    assert entry["msg"].startswith("'metods' is not a field of method 'cubic_spline' (did you mean 'methods'?); its fields are ")
    assert "include_samples" in entry["msg"]


def test_library_messages_are_bounded_for_a_huge_key():
    error = _error({**SPLINE, "k" * 10**6: 1})
    assert len(error.message) < 2_000 and "(1000000 characters, truncated)" in error.message
    json.dumps(error.errors)  # plain JSON types


QUINTIC = {"method": "quintic", "times": [0, 2], "start": {"position": 0}, "goal": {"position": 90}}


@pytest.mark.parametrize(
    "body, loc, message",
    [
        pytest.param(
            {**QUINTIC, "start": [0]},
            ("quintic", "start"),
            'start is a state, a JSON object {"position": ..., "velocity": ..., "acceleration": ...} '
            '(position required; velocity, acceleration optional), not a JSON array; e.g. "start": {"position": [0]}',
            id="state_as_a_list",
        ),
        pytest.param(
            {**QUINTIC, "goal": "home"},
            ("quintic", "goal"),
            'goal is a state, a JSON object {"position": ..., "velocity": ..., "acceleration": ...} '
            "(position required; velocity, acceleration optional), not a string",
            id="state_as_a_string",
        ),
        pytest.param(
            {**QUINTIC, "limits": 250},
            ("quintic", "limits"),
            'limits is a JSON object {"velocity": ..., "acceleration": ..., "jerk": ..., "position": ...} (each optional), not a number',
            id="limits_as_a_number",
        ),
        pytest.param(
            {**QUINTIC, "limits": {"velocity": "90 deg/s"}},
            ("quintic", "limits", "velocity", "number"),
            "limits.velocity is a positive number in the body's units (units/s, units being the positions': 90 for 90 deg/s with "
            "positions in degrees), or a list of one such number per joint; not '90 deg/s'",
            id="limit_with_a_unit",
        ),
        pytest.param(
            {**SPLINE, "limits": {"acceleration": [1, "2 rad/s^2"]}},
            ("cubic_spline", "limits", "acceleration", "list", 1),
            "limits.acceleration is a positive number in the body's units (units/s^2, units being the positions': 360 for 360 deg/s^2 "
            "with positions in degrees), or a list of one such number per joint; not '2 rad/s^2'",
            id="limit_list_with_a_unit",
        ),
    ],
)
def test_shape_errors_say_what_the_field_is_and_show_it(body, loc, message):
    """Issue 23: pydantic's "Input should be a valid dictionary or object to extract fields from" and "Input should be a
    valid number" (under a loc ending in its union tag) become the field's shape, its units and an example."""
    error = _error(body)
    assert [(tuple(e["loc"]), e["msg"]) for e in error.errors] == [(loc, message)]


def test_the_suggested_state_is_a_valid_state():
    """The example the message gives for "start": [0] is accepted as written."""
    (entry,) = _error({**QUINTIC, "start": [0]}).errors
    suggestion = json.loads("{" + entry["msg"].rpartition("e.g. ")[2] + "}")
    answer = planner.plan({**QUINTIC, "goal": {"position": [90]}, **suggestion})
    assert answer["knots"]["position"][0] == [0.0]
