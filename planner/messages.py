"""Clearer validation messages: pydantic's error entries rewritten to name the field, the rule and the fix.

``problem_errors(error, source)`` turns a ``ValidationError`` of a request model (``PlanProblem``,
``MinTimeRequest``: unions of the family models discriminated by ``method``) into the library's
``[{"loc", "msg", "type"}]`` entries; ``clear_errors(entries, source)`` rewrites entries in place of their
messages only (the HTTP layer keeps ``input``/``ctx``). Rewritten:

| pydantic | message |
|---|---|
| ``union_tag_not_found`` (no ``method``) | which methods exist |
| ``union_tag_invalid`` (unknown ``method``) | the value given and which methods exist |
| ``extra_forbidden`` | the method(s) that have that option, or the fields that exist |
| a body that is not an object | what it is instead, and that a JSON object is needed |
| a nested object given as something else (``"start": [0]``) | the object's fields, required first, and an example |
| a limit that is not a number (``"90 deg/s"``) | limits are numbers in the body's units |
| ``string_unicode`` (a lone surrogate) | strings must be valid Unicode |

Every string taken from the input (a key, a tag) is shown bounded and printable: ``bounded_text`` cuts
it at a length with a note of its size and writes lone surrogates as ``\\udXXX`` escapes, so a message
is always valid UTF-8 and small whatever the body held. The family models are read from the request
model the caller hands in (its union members and their ``model_fields``), never from a written list; this module
imports no request model (the fields other requests add to a plan body are handed in too: ``PLAN_EXTENSIONS``).
"""

from __future__ import annotations

import difflib
import functools
import json
import typing
from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel, TypeAdapter, ValidationError

MAX_MESSAGE_CHARS = 1_000
"""A message longer than this is cut (with a note of its length)."""
MAX_SHOWN_CHARS = 80
"""A value or key from the input quoted inside a message is cut at this length."""
DISCRIMINATOR = "method"
_NOTE_ROOM = 40
"""Characters of the truncation note ("... (N characters, truncated)")."""

_ROOT_TYPES = frozenset({"model_attributes_type", "model_type", "dict_type"})


def bounded_text(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` as valid UTF-8 of about ``limit`` characters at most: a longer one (by more than the note)
    is cut and ends with "... (N characters, truncated)"; lone surrogates (from JSON escapes such as
    "\\ud800") become the six characters of their escape."""
    if len(text) > limit + _NOTE_ROOM:  # so that bounding a bounded text again changes nothing
        text = f"{text[:limit]}... ({len(text)} characters, truncated)"
    if text.isascii():
        return text
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text


def shown_value(value: Any) -> str:
    """A scalar from the input as it reads in JSON ('bezier' quoted, null, 3), bounded and printable."""
    if isinstance(value, str):
        return f"'{bounded_text(value, MAX_SHOWN_CHARS)}'"
    if value is None or isinstance(value, (bool, int, float)):
        return bounded_text(json.dumps(value), MAX_SHOWN_CHARS)
    return _json_kind(value)


def _json_kind(value: Any) -> str:
    """What a value is, as JSON names it, with its article ("a JSON array", "null")."""
    if isinstance(value, dict):
        return "a JSON object"
    if isinstance(value, (list, tuple)):
        return "a JSON array"
    if isinstance(value, (bytes, bytearray)):
        return "raw bytes (not parsed as JSON)"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if value is None:
        return "null"
    return f"a {type(value).__name__}"


def _quoted_list(names: Iterable[str]) -> str:
    names = [f"'{n}'" for n in names]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


# --- the request model's families ---


def _family_tag(model: type) -> str | None:
    """The ``method`` Literal of a family model, or None for any other model."""
    field = getattr(model, "model_fields", {}).get(DISCRIMINATOR)
    if field is None:
        return None
    values = typing.get_args(field.annotation)
    return values[0] if len(values) == 1 and isinstance(values[0], str) else None


def _models_in_annotation(annotation: Any) -> list[type[BaseModel]]:
    """The BaseModel classes an annotation is or holds (through Annotated, Union, Optional, list)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found = []
    for argument in typing.get_args(annotation):
        found.extend(_models_in_annotation(argument))
    return found


def _models_in_core_schema(schema: Any) -> list[type[BaseModel]]:
    """Every model class named in a pydantic core schema (the union's members and their definitions), in the
    order the schema names them (depth first)."""
    found, stack = [], [schema]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            cls = node.get("cls")
            if isinstance(cls, type) and issubclass(cls, BaseModel):
                found.append(cls)
            stack.extend(reversed([v for k, v in node.items() if k != "cls" and isinstance(v, (dict, list))]))
        elif isinstance(node, list):
            stack.extend(reversed(node))
    return found


@functools.lru_cache(maxsize=16)
def families(source: Any) -> dict[str, type[BaseModel]]:
    """{method: family model} of a request model: the union type given (``planner.families.PlanProblem``,
    ``planner.min_time.schema.MinTimeRequest``) or the type a TypeAdapter validates, in the union's order."""
    models = _models_in_core_schema(source.core_schema) if isinstance(source, TypeAdapter) else _models_in_annotation(source)
    tagged = {}
    for model in models:
        tag = _family_tag(model)
        if tag is not None and (tag not in tagged or issubclass(model, tagged[tag])):  # the most derived model
            tagged[tag] = model
    return tagged


PLAN_EXTENSIONS: dict[str, frozenset[str]] = {}
"""{request: the fields it adds to a plan body}, for the message of such a field given in a plan ("'toppra' is an
option of a min-time request ..., not of a plan"). Handed in by the package's face (``planner/__init__.py``), which
imports the requests that extend a plan body (``planner.min_time.schema.MIN_TIME_FIELDS``): this module imports no
request model."""


# --- rewriting ---


def _nested_model(model: type[BaseModel], path: tuple) -> type[BaseModel] | None:
    """The model that holds the field at ``path`` (string keys from ``model`` down), or None if not a model path."""
    for part in path:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            return None
        inner = _models_in_annotation(field.annotation)
        if len(inner) != 1:
            return None
        model = inner[0]
    return model


def _extra_field_message(loc: tuple, tagged: dict[str, type[BaseModel]]) -> str | None:
    """The message for a field no model has there: which method has it, or which fields exist."""
    if len(loc) < 2 or not isinstance(loc[-1], str) or loc[0] not in tagged:
        return None
    method, field, shown = loc[0], loc[-1], shown_value(loc[-1])
    if len(loc) == 2:
        model = tagged[method]
        owners = [t for t, m in tagged.items() if t != method and field in m.model_fields]
        if owners:
            return f"{shown} is an option of method {_quoted_list(owners)}, not of '{method}'"
        request = next((request for request, fields in PLAN_EXTENSIONS.items() if field in fields), None)
        if request is not None and field not in model.model_fields:
            return f"{shown} is an option of {request}, not of a plan"
        where = f"method '{method}'"
    else:
        model = _nested_model(tagged[method], loc[1:-1])
        if model is None:
            return f"{shown} is not a field here"
        where = ".".join(map(str, loc[1:-1]))
    fields = model.model_fields
    names = [n for n in fields if n != DISCRIMINATOR and fields[n].is_required()]
    names += [n for n in fields if n != DISCRIMINATOR and not fields[n].is_required()]  # required first
    close = difflib.get_close_matches(field, names, n=1) or [n for n in names if n.startswith(field) or field.startswith(n)][:1]
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"{shown} is not a field of {where}{hint}; its fields are {', '.join(names)}"


def _object_field_message(loc: tuple, given: Any, tagged: dict[str, type[BaseModel]]) -> str | None:
    """The message for a nested object (a quintic's ``start``, ``limits``) given as something else: its fields and an example."""
    if len(loc) < 2 or loc[0] not in tagged or not all(isinstance(p, str) for p in loc[1:]):
        return None
    model = _nested_model(tagged[loc[0]], loc[1:])
    if model is None:
        return None
    fields = model.model_fields
    required = [n for n in fields if fields[n].is_required()]
    optional = [n for n in fields if not fields[n].is_required()]
    where, what = ".".join(loc[1:]), "a state, a JSON object" if model.__name__.endswith("State") else "a JSON object"
    shape = "{" + ", ".join(f'"{n}": ...' for n in required + optional) + "}"
    parts = [
        f"{', '.join(required)} required" if required else "",
        (f"{', '.join(optional)} optional" if required else "each optional") if optional else "",
    ]
    example = ""
    if len(required) == 1 and isinstance(given, (int, float, list)) and not isinstance(given, bool):
        example = f'; e.g. "{loc[-1]}": {{"{required[0]}": {bounded_text(json.dumps(given), MAX_SHOWN_CHARS)}}}'
    return f"{where} is {what} {shape} ({'; '.join(p for p in parts if p)}), not {_json_kind(given)}{example}"


LIMIT_UNITS = {
    "velocity": ("units/s", "90 for 90 deg/s"),
    "acceleration": ("units/s^2", "360 for 360 deg/s^2"),
    "jerk": ("units/s^3", "2000 for 2000 deg/s^3"),
}
"""Each limit's unit in the body's position units (deg, rad, m...), and an example in degrees."""


def _limit_number_message(loc: tuple, given: Any) -> str | None:
    """The message for a velocity, acceleration or jerk limit that is not a number ("90 deg/s")."""
    at = [i for i, part in enumerate(loc[:-1]) if part == "limits" and loc[i + 1] in LIMIT_UNITS]
    if not at or isinstance(given, (int, float)) and not isinstance(given, bool):
        return None
    quantity = loc[at[-1] + 1]
    unit, example = LIMIT_UNITS[quantity]
    return (
        f"limits.{quantity} is a positive number in the body's units ({unit}, units being the positions': {example} with positions in "
        f"degrees), or a list of one such number per joint; not {shown_value(given)}"
    )


def _root_message(error: dict) -> str:
    message = 'the body must be a JSON object such as {"method": "cubic_spline", "times": [...], "positions": [...]}'
    return f"{message}, not {_json_kind(error['input'])}" if "input" in error else message


def clear_message(error: dict, tagged: dict[str, type[BaseModel]]) -> str:
    """The message of one pydantic error entry (loc relative to the request model), rewritten where it helps."""
    loc, kind = tuple(error.get("loc", ())), error.get("type", "")
    names = _quoted_list(tagged) if tagged else ""
    if kind == "union_tag_not_found" and not loc and tagged:
        return f"method is required: give one of {names}"
    if kind == "union_tag_invalid" and not loc and tagged:
        given = error.get("input", {}).get(DISCRIMINATOR) if isinstance(error.get("input"), dict) else (error.get("ctx") or {}).get("tag")
        return f"method {shown_value(given)} is not a method: give one of {names}"
    if kind == "extra_forbidden":
        message = _extra_field_message(loc, tagged)
        if message:
            return message
    if kind in _ROOT_TYPES and not loc:
        return _root_message(error)
    if kind in _ROOT_TYPES and "input" in error:
        message = _object_field_message(loc, error["input"], tagged)
        if message:
            return message
    if kind in ("float_type", "float_parsing") and "input" in error:
        message = _limit_number_message(loc, error["input"])
        if message:
            return message
    if kind == "string_unicode":
        return "strings and keys must be valid Unicode text: one here holds a lone surrogate (such as \\ud800), which UTF-8 cannot encode"
    return bounded_text(str(error.get("msg", "")))


def clear_errors(errors: Iterable[dict], source: Any, prefix: tuple = ()) -> list[dict]:
    """Copies of pydantic error entries with clearer messages and printable, bounded ``loc`` parts.

    errors: dicts with "loc", "msg", "type" (and any other keys, kept); source: the request model, as
    for ``families``; prefix: leading ``loc`` parts outside the request model (FastAPI's "body")."""
    tagged = families(source)
    cleared = []
    for error in errors:
        loc = tuple(error.get("loc", ()))
        inner = loc[len(prefix) :] if loc[: len(prefix)] == prefix else loc
        entry = dict(error)
        entry["msg"] = clear_message({**error, "loc": inner}, tagged)
        entry["loc"] = tuple(bounded_text(p, MAX_SHOWN_CHARS) if isinstance(p, str) else p for p in loc)
        cleared.append(entry)
    return cleared


def problem_errors(error: ValidationError, source: Any) -> list[dict]:
    """A request model's ValidationError as the library's [{"loc", "msg", "type"}] entries, messages cleared."""
    return [{"loc": e["loc"], "msg": e["msg"], "type": e["type"]} for e in clear_errors(error.errors(include_url=False), source)]
