"""Request validation on the ground floor: ``validate(adapter, body)`` validates a body with a pydantic TypeAdapter and
raises pydantic's errors as ``InvalidProblem`` (``invalid_problem``), with the library's clear messages
(``planner.messages``). Every request model's parse calls it: plans (``planner.plan.parse_problem``), min-time,
task plans and robot specs.
"""

from __future__ import annotations

from typing import Any

from pydantic import TypeAdapter, ValidationError

from .errors import InvalidProblem
from .messages import problem_errors

SUMMARY_ENTRIES = 5
"""Error entries quoted in the InvalidProblem's message (all of them are in its ``errors``)."""


def validate(adapter: TypeAdapter, body: Any):
    """``adapter.validate_python(body)``, with pydantic's errors raised as InvalidProblem (``invalid_problem``). (Its core
    validator is called directly: the adapter's wrapper only passes its default options on, at a microsecond a request.)"""
    try:
        return adapter.validator.validate_python(body)
    except ValidationError as error:
        raise invalid_problem(error, adapter) from None


def invalid_problem(error: ValidationError, source: Any) -> InvalidProblem:
    """A request model's ValidationError as InvalidProblem: ``errors`` [{"loc", "msg", "type"}] with the cleared
    messages (source: the request model or its TypeAdapter, ``planner.messages.families``), and a message that
    quotes the first SUMMARY_ENTRIES of them as ``loc: msg``."""
    errors = problem_errors(error, source)
    summary = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'body'}: {e['msg']}" for e in errors[:SUMMARY_ENTRIES])
    return InvalidProblem(summary, errors=errors)
