"""A batch's request checks, made before anything runs: its kind (a batchable kind of ``planner.kinds.KINDS``) and
its ``fields`` (top-level keys of that kind's responses, ``KindRecord.response_keys``)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..errors import InvalidProblem, KindUnavailable
from ..kinds import KINDS, KindRecord, batchable_kinds
from ..messages import bounded_text


def batch_kind(kind: Any) -> KindRecord:
    """The record of a batch's ``kind`` (a wire name: "plan", "min-time", ...); KindUnavailable (loc ``kind``) when it
    is no batchable kind."""
    kinds = batchable_kinds()
    if not isinstance(kind, str) or kind not in kinds:
        shown = ", ".join(repr(str(name)) for name in kinds)
        raise KindUnavailable(f"kind must be one of {shown}, got {bounded_text(repr(kind), 80)}", loc=("kind",))
    return KINDS[kind]


def check_request(kind: str, fields: Iterable[str] | None) -> tuple[str, ...] | None:
    """Validate a batch's kind and fields before anything runs: the fields as a tuple (None: whole responses).

    fields: a list of top-level response keys, or one comma-separated string. Raises KindUnavailable for an
    unknown kind, InvalidProblem (loc ``fields``) for an empty list or a name that is no key of the kind's
    responses (``KindRecord.response_keys``)."""
    record = batch_kind(kind)
    if fields is None:
        return None
    if isinstance(fields, str):
        fields = [part.strip() for part in fields.split(",") if part.strip()]
    if not isinstance(fields, Iterable):
        raise InvalidProblem(f"fields must be a list of top-level response keys, got {type(fields).__name__}", loc=("fields",))
    fields = tuple(dict.fromkeys(fields))
    if not fields or not all(isinstance(name, str) and name for name in fields):
        raise InvalidProblem("fields must be a non-empty list of top-level response keys (or left out for whole responses)", loc=("fields",))
    keys = record.response_keys
    unknown = [name for name in fields if name not in keys]
    if unknown:
        shown = ", ".join(repr(bounded_text(name, 80)) for name in unknown[:5])
        raise InvalidProblem(
            f"fields: {shown} {'is not a key' if len(unknown) == 1 else 'are not keys'} of a {kind} response; its keys are {', '.join(sorted(keys))}",
            loc=("fields",),
        )
    return fields
