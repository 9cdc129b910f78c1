"""TEST ONLY: solver tasks that fail or take time by construction, for the tests of the solver pool (never shipped).

``FAULT_TASKS`` are added to a pool's table by the tests (``SolverPool(..., tasks=TEST_TASKS)``, ``tests.slow_app``).
A worker imports this module when it reads its task table (each task is pickled by its module and name), so it
imports nothing heavy: a worker starting with these tasks is as quick to warm as a shipped one.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

from api.tasks import TASKS
from api.worker_process import serve


def sleep(seconds: float, time_budget_s: float | None = None) -> float:
    """A task that only takes time (tests of the deadline machinery): ``seconds`` [s], answered."""
    time.sleep(seconds)
    return seconds


def budget(time_budget_s: float | None = None) -> float | None:
    """The budget the task was given [s] (tests of the budget passing)."""
    return time_budget_s


class _Unpicklable:
    def __reduce__(self):
        raise TypeError("this object refuses to be pickled")


def _serving():
    """(the worker's end of the pipe, the sequence number of the message being answered): the locals of the worker's
    main loop, ``api.worker_process.serve``, read from its frame (this task runs inside it)."""
    frame = sys._getframe(1)
    while frame is not None and frame.f_code is not serve.__code__:
        frame = frame.f_back
    if frame is None:
        raise RuntimeError("misbehave runs inside a solver worker only")
    return frame.f_locals["connection"], frame.f_locals["sequence"]


def misbehave(kind: str, time_budget_s: float | None = None) -> Any:
    """Fail inside the worker in one way.

    kinds: raise (RuntimeError), memory (MemoryError), base (a BaseException that is no Exception), exit
    (the process ends mid-task), hang (never answers), unpicklable (an answer that cannot be pickled),
    garbage (bytes that are no pickle before the answer), extra_reply (a second answer after the first)."""
    if kind == "raise":
        raise RuntimeError("injected failure")
    if kind == "memory":
        raise MemoryError("injected")
    if kind == "base":
        raise KeyboardInterrupt("injected")
    if kind == "exit":
        os._exit(3)
    if kind == "hang":
        while True:
            time.sleep(1)
    if kind == "unpicklable":
        return _Unpicklable()
    if kind == "garbage":
        connection, _ = _serving()
        connection.send_bytes(b"not a pickle")
        return "after the garbage"
    if kind == "extra_reply":
        connection, sequence = _serving()
        connection.send((sequence, "ok", "first answer"))
        return "second answer"
    raise ValueError(f"unknown kind {kind!r}")


FAULT_TASKS = {"sleep": sleep, "budget": budget, "misbehave": misbehave}
TEST_TASKS = {**TASKS, **FAULT_TASKS}
"""The shipped tasks and the fault tasks: the table of the tests' pools."""
