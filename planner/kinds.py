"""The request kinds: one registry that the routes, the solver workers, the batches and the CLI all read.

A kind is what a request asks for (a plan, a minimum-time comparison, a task-space plan, a plot). Its record
names the call that validates a body, the call that answers it, whether that call takes a time budget or the
batch's ``fields``, and every top-level key its response can have. The calls are named as ``"module:function"``
and imported on first use, so reading the registry never loads Pinocchio, CasADi or Dask (and this module, which
imports nothing of the planner, sits below everything that reads it).

To add a kind:

1. here: a ``Kind`` member (its value is the wire name: a batch's ``kind``, the CLI's ``--kind``, the route's
   path ``/v1/<value>``) and its ``KindRecord`` in ``KINDS``: the parse and answer calls, ``takes_budget``,
   ``takes_fields``, ``response_keys`` (every top-level key of its response) and ``batchable``;
2. the answer call itself, in the kind's own module (``body -> dict`` of JSON types, numpy arrays allowed);
3. the route, if the service serves it (``api/routes/``, reading ``KINDS[kind]``) and, if it runs on the solver
   workers, its task (``api/tasks.py``, named ``api.tasks.task_name(kind)``).

Nothing else changes: ``planner.batch``, ``planner batch --kind`` (its choices), POST /v1/batch and the checks of
``fields`` read the record.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from functools import cache
from typing import Any


class Kind(StrEnum):
    """The request kinds, spelled as on the wire (a batch's ``kind``, the CLI's ``--kind``)."""

    PLAN = "plan"
    MIN_TIME = "min-time"
    TASK_PLAN = "task-plan"
    PLOT = "plot"


class Status(StrEnum):
    """Status words of the responses: a minimum-time method's entry (ok, failed, not_applicable), a batch item's
    ``status`` (ok, error), and the error type of a batch item that never ran (not_run)."""

    OK = "ok"
    FAILED = "failed"
    NOT_APPLICABLE = "not_applicable"
    ERROR = "error"
    NOT_RUN = "not_run"


@dataclass(frozen=True)
class KindRecord:
    """One kind.

    parse: ``"module:function"``, body (dict) -> validated request (raises planner.errors.InvalidProblem);
    answer: ``"module:function"``, body -> response dict of plain JSON types (numpy arrays allowed for the large
    fields); takes_budget: answer takes ``time_budget_s`` [s]; response_keys: every top-level key a response can
    have (what a batch's ``fields`` may name); batchable: a batch or the CLI may run it; takes_fields: answer
    takes ``fields`` (a tuple of response keys, or None) and builds only those keys."""

    kind: Kind
    summary: str
    parse: str
    answer: str
    takes_budget: bool
    response_keys: frozenset[str]
    batchable: bool = True
    takes_fields: bool = False

    def parser(self) -> Callable[[Any], Any]:
        return resolve(self.parse)

    def answerer(self) -> Callable[..., dict]:
        return resolve(self.answer)


@cache
def resolve(reference: str) -> Callable[..., Any]:
    """The function named by ``"module:function"``, imported on first use."""
    module, _, name = reference.partition(":")
    return getattr(importlib.import_module(module), name)


PLAN_KEYS = frozenset(
    ("method", "dof", "duration", "breaks", "basis", "segments", "knots", "peaks", "samples", "position_extremes", "limits_check")
    + ("time_scaling", "duration_rounding", "solver", "task_space")
)
MIN_TIME_KEYS = frozenset(("method", "dof", "robot", "start_time", "planned_duration", "baseline", "methods", "fastest", "fastest_same_path"))
TASK_PLAN_KEYS = frozenset(
    ("kind", "robot", "duration", "start_time", "path", "timing", "mapping", "orientation_format", "samples", "task_samples", "joint_plan")
    + ("ik", "limits", "limits_check", "peaks", "peaks_from", "task_peaks", "task_error", "task_space", "singularity", "time_scaling")
)

KINDS: dict[Kind, KindRecord] = {
    Kind.PLAN: KindRecord(
        Kind.PLAN, "a joint-space plan", "planner.plan:parse_problem", "planner.batch.answers:plan_response", False, PLAN_KEYS, takes_fields=True
    ),
    Kind.MIN_TIME: KindRecord(
        Kind.MIN_TIME, "minimum time, compared across methods", "planner.min_time:parse_min_time", "planner.min_time:min_time", True, MIN_TIME_KEYS
    ),
    Kind.TASK_PLAN: KindRecord(
        Kind.TASK_PLAN, "a task-space plan for a robot", "planner.task:parse_task_plan", "planner.task:task_plan_response", False, TASK_PLAN_KEYS
    ),
}
"""{kind: record}; the plot kind is served by the routes only and has no record here yet."""


def batchable_kinds() -> tuple[Kind, ...]:
    """The kinds a batch (``planner.batch``, ``planner batch --kind``, POST /v1/batch) may run, in KINDS' order."""
    return tuple(kind for kind, record in KINDS.items() if record.batchable)
