"""The tasks a solver worker answers: the default task table of ``api.pool.SolverPool``.

One task per request kind (``planner.kinds.Kind``), named by the kind; a kind asked of a task-plan body (its
minimum time along the task path, its figure) is a variant named ``"<kind>/task-plan"`` (``task_name``); one
chunk of POST /v1/batch is ``BATCH_CHUNK``. Each task is a module-level function ``task(*args, time_budget_s=None)``
(the budget in s, given by the pool); the heavy modules (toppra, matplotlib, Pinocchio) are imported inside it, so
the server process, which imports this module for the names, never loads them. A large answer leaves the worker as
JSON bytes, serialized there: a plan of 10k knots x 7 joints crosses the process boundary as one buffer (pickling
its dict of arrays there and back cost ~40 ms, more than the solve).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from planner.kinds import Kind


def task_name(kind: Kind, of: Kind | None = None) -> str:
    """The pool's name of the task answering ``kind`` (``"min-time"``), or ``kind`` asked of a body of kind ``of``
    (``task_name(Kind.MIN_TIME, of=Kind.TASK_PLAN)``: ``"min-time/task-plan"``)."""
    return str(kind) if of is None else f"{kind}/{of}"


BATCH_CHUNK = "batch-chunk"
"""The pool's name of the task answering one chunk of POST /v1/batch (``planner.batch.run_chunk``)."""
PLOTTED_KINDS = (Kind.PLAN, Kind.MIN_TIME)
"""The kinds of body POST /v1/plot draws (its ``?kind=``): a plan's motion, the min-time methods' profiles."""


def plan(problem, time_budget_s: float | None = None) -> bytes:
    """The response of a plan body (a validated problem, or the body itself when its URDF robot is built here) as JSON
    bytes: with ``task_space`` for a problem with a robot (``planner.task.forward.plan_response``), else
    ``planner.contract.response``."""
    import numpy as np

    import planner
    from api.responses import dumps
    from planner.contract import response
    from planner.plan import overflow_is_typed

    result = planner.solve(problem)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"), overflow_is_typed():
        if result.robot is None:
            return dumps(response(result, lists=False, release=True))
        from planner.task.forward import plan_response  # loads Pinocchio: only for a problem with a robot

        return dumps(plan_response(result, lists=False, release=True))


def min_time(request, time_budget_s: float | None = None) -> bytes:
    """The min-time comparison of a validated request (or a body with a URDF robot), as JSON bytes, within the budget."""
    from api.responses import dumps
    from planner.min_time import solve_min_time

    return dumps(solve_min_time(request, time_budget_s=time_budget_s))


def plot(kind: Kind, body: dict, fmt: str, jerk: bool, time_budget_s: float | None = None) -> bytes:
    """The figure (``fmt``: png | svg bytes) of a body of ``kind`` (one of PLOTTED_KINDS); ``jerk``: a plan's jerk panel."""
    from planner import plot as figures

    if kind == Kind.MIN_TIME:
        return figures.min_time_figure(body, fmt)
    return figures.plan_figure(body, fmt, jerk=jerk)


def task_plan(request, time_budget_s: float | None = None) -> bytes:
    """The response of a validated task-plan request, as JSON bytes."""
    from api.responses import dumps
    from planner.task import solve_task_plan

    return dumps(solve_task_plan(request).response())


def task_plan_min_time(request, time_budget_s: float | None = None) -> bytes:
    """The minimum time along a task-plan request's path, as JSON bytes, within the budget."""
    from api.responses import dumps
    from planner.task.min_time import solve_task_min_time

    return dumps(solve_task_min_time(request, time_budget_s=time_budget_s))


def task_plan_plot(request, fmt: str, time_budget_s: float | None = None) -> bytes:
    """The figure (``fmt``: png | svg bytes) of a validated task-plan request."""
    from planner.task.plot import task_plan_figure

    return task_plan_figure(request, fmt)


def batch_chunk(kind: str, fields: tuple[str, ...] | None, items: list, time_budget_s: float | None = None):
    """``planner.batch.run_chunk`` of one chunk of POST /v1/batch [(default id, body), ...], starting no item past
    the pool's budget [s]; its ChunkOutput (the items as JSON lines)."""
    from planner.batch import run_chunk

    return run_chunk(kind, fields, items, None if time_budget_s is None else time.time() + time_budget_s)


TASKS: dict[str, Callable[..., Any]] = {
    task_name(Kind.PLAN): plan,
    task_name(Kind.MIN_TIME): min_time,
    task_name(Kind.MIN_TIME, of=Kind.TASK_PLAN): task_plan_min_time,
    task_name(Kind.PLOT): plot,
    task_name(Kind.PLOT, of=Kind.TASK_PLAN): task_plan_plot,
    task_name(Kind.TASK_PLAN): task_plan,
    BATCH_CHUNK: batch_chunk,
}
"""{task name: task}: everything a shipped solver worker can be asked to run."""
