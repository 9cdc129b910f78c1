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
        (None, PlanProblem),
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
    (entry,) = clear_errors([{"loc": (), "msg": "...", "type": "union_tag_invalid", "input": {"method": "m" * 10**6}}])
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
