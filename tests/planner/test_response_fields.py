"""``planner.contract.response(plan, fields=...)``: each key alone is the full response's key, bit for bit, and a
plan fails with fields exactly when its full response does.

References: the full response of the same Plan (its JSON bytes with orjson, numpy arrays included), and the typed
error the full response raises.
"""

from __future__ import annotations

import orjson
import pytest

import planner
from planner import contract
from planner.formats import OUTPUT_FIELDS, OutputOptions, orjson_default
from planner.plan import parse_problem, solve
from tests.seeds import SEED_000, SEED_001, SEED_002, SEED_003, SEED_004

VARIANTS = {
    "seed_000": SEED_000,
    "seed_001": SEED_001,
    "seed_002_normalized_ros2": {**SEED_002, "basis": "normalized", "profile_format": "ros2", "samples": 7},
    "seed_003": SEED_003,
    "seed_004_local": {**SEED_004, "basis": "local"},
    "position_limits_rounded": {
        "method": "quintic",
        "times": [0.1, 1.37],
        "start": {"position": [0.0, 0.3]},
        "goal": {"position": [1.0, -0.2]},
        "limits": {"position": [[-2, 2], [-1, 1]], "velocity": 1.0},
        "sample_period": 0.01,
        "duration_rounding": "up_to_period",
    },
}


def json_bytes(value) -> bytes:
    """The JSON the service writes, the solve's wall time removed (it differs between two solves)."""
    if isinstance(value.get("solver"), dict):
        value = {**value, "solver": {k: v for k, v in value["solver"].items() if k != "solve_time_s"}}
    return orjson.dumps(value, default=orjson_default, option=orjson.OPT_SERIALIZE_NUMPY)


@pytest.mark.parametrize("lists", [True, False])
@pytest.mark.parametrize("name", VARIANTS)
def test_each_key_alone_is_the_full_responses_key_bit_for_bit(name, lists):
    plan = solve(VARIANTS[name])
    full = contract.response(plan, lists=lists)
    assert tuple(full) == tuple(key for key in contract.RESPONSE_KEYS if key in full)
    for key in contract.RESPONSE_KEYS:
        alone = contract.response(solve(VARIANTS[name]), fields=(key,), lists=lists)
        assert json_bytes(alone) == json_bytes({key: full[key]} if key in full else {}), key
    if lists:  # planner.plan is this response (the solve's wall time aside)
        served = planner.plan(VARIANTS[name])
        assert json_bytes(served) == json_bytes(full)


def test_fields_keep_their_order_and_skip_keys_of_other_writers():
    plan = solve(SEED_001)
    body = contract.response(plan, fields=("time_scaling", "duration", "task_space", "peaks"))
    assert list(body) == ["time_scaling", "duration", "peaks"]
    assert body["duration"] == SEED_001["times"][-1] - SEED_001["times"][0]


@pytest.mark.parametrize("fields", [("duration",), ("samples",), ("limits_check",)])
def test_a_plan_beyond_the_sample_cap_fails_with_fields_as_in_full(fields):
    body = {"method": "quintic", "times": [0, 100], "start": {"position": 0}, "goal": {"position": 1}, "sample_period": 1e-9}
    with pytest.raises(planner.InvalidProblem) as full:
        contract.response(solve(body))
    with pytest.raises(planner.InvalidProblem) as alone:
        contract.response(solve(body), fields=fields)
    assert str(alone.value) == str(full.value) and "above the caps" in str(full.value)


def test_the_plan_models_carry_the_output_options_flat_with_their_schema():
    """Every family's request schema holds each output option with OutputOptions' own schema (one declaration), and
    ``problem.output`` gives back what the body set."""
    options = OutputOptions.model_json_schema()["properties"]
    for name, family in planner.FAMILIES.items():
        properties = family.request_model.model_json_schema()["properties"]
        for field in OUTPUT_FIELDS:
            assert properties[field] == options[field], (name, field)
    given = {"sample_period": 0.25, "duration_rounding": "up_to_period", "basis": "normalized", "profile_format": "ros2", "joint_names": ["a"]}
    problem = parse_problem({"method": "quintic", "times": [0, 2], "start": {"position": 0}, "goal": {"position": 1}, **given})
    assert problem.output == OutputOptions(**given) and problem.output.names(1) == ["a"]
    assert OutputOptions().names(3) == ["joint_0", "joint_1", "joint_2"]
