"""One solver worker process: its main loop (inside the worker) and the server's handle on it (process and pipe).

The protocol on the pipe: the worker says ``("ready", pid)`` once warm, then answers each ``(seq, task, args,
budget_s)`` with exactly one ``(seq, status, ...)``: ``("ok", answer)``, ``("planner_error", class name, message,
errors)``, ``("exception", text)``, ``("exhausted", text)`` or ``("fatal", text)`` (the last two: it exits after
the reply). ``None`` or EOF stops it.

The task table ({name: function}, ``api.tasks.TASKS`` by default) is an argument of the process: pickle sends each
function by reference (its module and name), so the worker imports the task's module when it reads its table at
start. The modules of ``PRELOAD`` (and the pool adds its tasks' modules) are imported once by the ``forkserver``,
so a fresh worker finds them loaded; a task module outside it (a test's) is imported by each worker as it starts.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Mapping
from typing import Any

from planner.errors import PlannerError

READY_TIMEOUT_S = 60.0
"""Longest wait for a new worker's warm-up (a fresh forkserver imports the planner first)."""
STOP_TIMEOUT_S = 2.0
"""A worker asked to stop gets this long before it is killed."""
WORKER_NICENESS = 5
"""Default CPU niceness of the solver workers (``Settings.solver_worker_nice``): when the server process has
cheap plans to answer, the kernel gives it the cores first (about 3:1 against a busy worker); alone, a worker
still gets a whole core."""
PRELOAD = [
    "api.worker_process",
    "api.tasks",
    "numba",  # planner imports these only where it needs them (planner.compiled, planner.qp): a worker needs them at once
    "scipy.optimize",
    "scipy.sparse.linalg",
    "planner.min_time",
    "planner.plot",
    "toppra.algorithm",
    "toppra.constraint",
    "ruckig",
    "matplotlib.figure",
    "matplotlib.backends.backend_agg",
    "planner.task.plot",
    "planner.task.min_time",
    "planner.batch",
]
"""Imported once by the forkserver, so every worker starts with the peers loaded: a fresh worker's first
TOPP-RA or plot would otherwise spend most of a second importing toppra or matplotlib (the server process
itself never imports them)."""

TaskTable = Mapping[str, Callable[..., Any]]
"""{task name: module-level function ``f(*args, time_budget_s=None)``}: what a worker can be asked to run."""


def pickled(message: Any) -> memoryview:
    """The pickle of ``message``, as the buffer it was written to (not copied: a plan's answer can be 100 MB)."""
    from multiprocessing.reduction import ForkingPickler

    return ForkingPickler.dumps(message)


def _reply_for(tasks: TaskTable, name: str, args: tuple, budget_s: float | None) -> tuple[tuple, bool]:
    """((status, ...), exit_after) for one task: its answer or its failure, never an exception."""
    try:
        return ("ok", tasks[name](*args, time_budget_s=budget_s)), False
    except PlannerError as error:
        return ("planner_error", type(error).__name__, error.message, error.errors), False
    except MemoryError as error:  # the heap may be left fragmented or huge: answer, then make way for a fresh worker
        return ("exhausted", f"the solver worker ran out of memory ({error or 'MemoryError'})"), True
    except Exception as error:  # an unexpected failure: the server logs it and answers 500
        return ("exception", f"{type(error).__name__}: {error}"), False
    except BaseException as error:  # KeyboardInterrupt, SystemExit, GeneratorExit...: the worker's state is unknown
        return ("fatal", f"{type(error).__name__}: {error}"), True


def serve(connection, tasks: TaskTable, niceness: int = 0) -> None:
    """Worker main loop: warm up, say ready, then answer (seq, task, args, budget) messages until None or EOF.

    Every message gets exactly one reply (seq, status, ...); a worker that cannot read its request or send
    its reply, or whose task ran out of memory or raised a BaseException, exits after it and the server
    replaces it. ``connection`` and ``sequence`` (the message being answered) are this frame's locals."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle; it stops the workers
    if niceness:
        with contextlib.suppress(OSError):
            os.nice(niceness)
    from planner.qp import warm_up

    # the QP plugins only: the compiled kernels (planner.plan.warm_kernels) load on a worker's first use of them, from the cache
    # the server's own warm-up filled; most workers never need them (the server process runs the small plans that do), and
    # loading them here (or in the forkserver) pushed a fresh worker's first heavy request past a short deadline
    warm_up()
    connection.send(("ready", os.getpid()))
    sequence = None
    while True:
        try:
            message = connection.recv()
        except BaseException:  # EOF (the server is gone) or a request it cannot read: exit, be replaced
            return
        if message is None:
            return
        try:
            sequence, name, args, budget_s = message
            reply, exit_after = _reply_for(tasks, name, args, budget_s)
        except BaseException as error:  # a malformed message
            reply, exit_after = ("exception", f"malformed task message: {type(error).__name__}"), True
        try:
            payload = pickled((sequence, *reply))
        except MemoryError:
            payload, exit_after = pickled((sequence, "exhausted", "the solver worker ran out of memory sending its answer")), True
        except BaseException as error:  # an answer that cannot be pickled: say so instead
            payload = pickled((sequence, "exception", f"cannot send the result: {type(error).__name__}: {error}"))
        try:
            connection.send_bytes(payload)
        except BaseException:
            return
        if exit_after:
            return


_MAIN_LOCK = threading.Lock()


@contextlib.contextmanager
def _main_module_hidden():
    """Start a worker without naming ``__main__`` to it: a worker needs only this module and its tasks' modules, and
    re-running the parent's main script (a REPL, ``python - <<EOF``, a notebook, an unguarded script) would fail or
    start the service again."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    with _MAIN_LOCK:
        saved = {name: main.__dict__[name] for name in ("__file__", "__spec__") if name in main.__dict__}
        main.__dict__.pop("__file__", None)
        main.__spec__ = None  # multiprocessing reads __spec__ and __file__ to name the main module
        try:
            yield
        finally:
            main.__dict__.pop("__spec__", None)
            main.__dict__.update(saved)


def importable_in_a_worker(tasks: TaskTable) -> None:
    """Raise ValueError for a task a worker could not import: a function of ``__main__`` (hidden from the workers),
    a lambda or a nested function (pickle names a function by its module and name)."""
    for name, function in tasks.items():
        module, qualified = getattr(function, "__module__", None), getattr(function, "__qualname__", "")
        if module in (None, "__main__") or "<" in qualified:
            raise ValueError(f"solver task {name!r} ({module}.{qualified}) is not importable in a worker: define it at a module's top level")


class WorkerProcess:
    """One worker process (``serve`` over ``tasks``) and the parent's end of its pipe."""

    def __init__(self, context, tasks: TaskTable, niceness: int = 0) -> None:
        parent_end, child_end = context.Pipe(duplex=True)
        try:
            self.process = context.Process(target=serve, args=(child_end, dict(tasks), niceness), name="planner-solver", daemon=True)
            with _main_module_hidden():
                self.process.start()
        except BaseException:
            parent_end.close()
            raise
        finally:
            child_end.close()
        self.connection = parent_end
        self.tasks = 0
        """Tasks answered so far (the pool retires a worker at ``max_tasks``)."""

    def wait_ready(self, timeout: float) -> bool:
        """True once the worker said it is warm; False if it died, answered something else or took too long."""
        try:
            if not self.connection.poll(max(0.0, timeout)):
                return False
            reply = self.connection.recv()
        except BaseException:
            return False
        return isinstance(reply, tuple) and len(reply) == 2 and reply[0] == "ready"

    def idle_and_healthy(self) -> bool:
        """Alive, and nothing on its pipe (an idle worker that wrote something, or closed it, is broken)."""
        try:
            return self.process.is_alive() and not self.connection.poll(0)
        except BaseException:
            return False

    def kill(self) -> None:
        """SIGKILL, then reap it (no zombie), then close the pipe. Never raises."""
        with contextlib.suppress(BaseException):
            if self.process.is_alive():
                self.process.kill()
        with contextlib.suppress(BaseException):
            self.process.join(timeout=5)
        with contextlib.suppress(BaseException):
            self.connection.close()

    def stop(self) -> None:
        """Ask it to exit; kill it if it does not within STOP_TIMEOUT_S."""
        with contextlib.suppress(BaseException):
            self.connection.send(None)
        with contextlib.suppress(BaseException):
            self.process.join(timeout=STOP_TIMEOUT_S)
        self.kill()
