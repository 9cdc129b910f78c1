"""Solver worker processes: the hard per-request deadline.

A solver call cannot be interrupted from Python: toppra's stages, OSQP's setup, qpOASES and matplotlib's
rendering run in C or hold the interpreter until they return. So the computations that can run long
(min-time, plots, ``enforce_limits`` QPs, plans above ``Settings.inprocess_max_*``) run in persistent
worker processes, each warmed by ``planner.warm_up()``. The request thread sends the validated request
over a pipe and waits until the deadline; past it, the worker is killed (SIGKILL), a replacement is
started at once, and the request gets 503 with the reason. Small plans stay in the server process: the
process hop costs about a millisecond, several times a seed plan's whole solve.

Workers come from a ``forkserver`` that has imported the planner once, so a replacement is ready in
about 0.1 s (a fork plus the warm-up) rather than the seconds of a fresh interpreter. The forkserver
reaps its children; ``join`` after ``kill`` collects the exit status, so no zombie is left. Thread-safe:
FastAPI runs the solver routes in its thread pool, and each worker serves one request at a time.
"""
from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
from typing import Any, Callable

from planner import PlannerError, SolverTimeout

logger = logging.getLogger("api.workers")

READY_TIMEOUT_S = 60.0
"""Longest wait for a new worker's warm-up (a fresh forkserver imports the planner first)."""
PRELOAD = ["api.workers", "planner.min_time", "planner.plot", "toppra.algorithm", "toppra.constraint", "ruckig", "matplotlib.figure", "matplotlib.backends.backend_agg"]
"""Imported once by the forkserver, so every worker starts with the peers loaded: a fresh worker's first
TOPP-RA or plot would otherwise spend most of a second importing toppra or matplotlib (the server process
itself never imports them)."""
STOP_TIMEOUT_S = 2.0
"""A worker asked to stop gets this long before it is killed."""


class WorkerUnavailable(SolverTimeout):
    """No solver worker could serve the request: the deadline passed waiting for one, or it died. 503."""

    kind = "worker_unavailable"


class RequestDeadlineExceeded(SolverTimeout):
    """The request ran past its hard deadline; its worker was killed. 503."""

    kind = "request_deadline"


# --- tasks: run inside a worker, named in the message so that only these can be called ---

def _plan(problem) -> bytes:
    """The response as JSON bytes: serialized here, a large plan crosses the process boundary as one
    buffer (10k knots x 7 joints: pickling the dict of arrays there and back cost ~40 ms, more than
    the solve)."""
    import planner
    from api.responses import dumps

    return dumps(planner.solve_problem(problem))


def _min_time(request) -> bytes:
    from api.responses import dumps
    from planner.min_time import solve_min_time

    return dumps(solve_min_time(request))


def _plot(kind: str, body: dict, fmt: str, jerk: bool) -> bytes:
    from planner import plot

    if kind == "min-time":
        return plot.min_time_figure(body, fmt)
    return plot.plan_figure(body, fmt, jerk=jerk)


def _sleep(seconds: float) -> float:
    """A task that only takes time (tests of the deadline machinery)."""
    time.sleep(seconds)
    return seconds


TASKS: dict[str, Callable[..., Any]] = {"plan": _plan, "min_time": _min_time, "plot": _plot, "sleep": _sleep}


def _serve(connection) -> None:
    """Worker main loop: warm up, say ready, then answer (task, args) messages until None or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle; it stops the workers
    import planner

    planner.warm_up()
    connection.send(("ready", os.getpid()))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        name, args = message
        try:
            reply = ("ok", TASKS[name](*args))
        except PlannerError as error:
            reply = ("planner_error", type(error).__name__, error.message, error.errors)
        except Exception as error:  # an unexpected failure: the server logs it and answers 500
            reply = ("exception", f"{type(error).__name__}: {error}")
        try:
            connection.send(reply)
        except Exception as error:  # an unpicklable result
            connection.send(("exception", f"cannot send the result: {type(error).__name__}: {error}"))


_MAIN_LOCK = threading.Lock()


@contextlib.contextmanager
def _main_module_hidden():
    """Start a worker without naming ``__main__`` to it: a worker needs only ``api.workers``, and re-running
    the parent's main script (a REPL, ``python - <<EOF``, a notebook, an unguarded script) would fail or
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


class _Worker:
    """One worker process and the parent's end of its pipe."""

    def __init__(self, context) -> None:
        parent_end, child_end = context.Pipe(duplex=True)
        self.process = context.Process(target=_serve, args=(child_end,), name="planner-solver", daemon=True)
        with _main_module_hidden():
            self.process.start()
        child_end.close()
        self.connection = parent_end
        self.ready = False
        self.settled = threading.Event()
        """Set once a welcomed worker is warm (or has failed to be)."""
        self.tasks = 0

    def wait_ready(self, timeout: float) -> bool:
        if not self.ready and self.connection.poll(max(0.0, timeout)):
            self.ready = self.connection.recv()[0] == "ready"
        return self.ready

    def kill(self) -> None:
        """SIGKILL, then reap it (no zombie), then close the pipe."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(timeout=5)
        self.connection.close()

    def stop(self) -> None:
        """Ask it to exit; kill it if it does not within STOP_TIMEOUT_S."""
        try:
            self.connection.send(None)
        except (OSError, ValueError):
            pass
        self.process.join(timeout=STOP_TIMEOUT_S)
        self.kill()


class SolverPool:
    """Up to ``size`` worker processes; ``run(task, *args)`` answers within ``deadline_s`` or raises a 503 error.

    Workers start on first use (``start()`` starts them all, as the app's lifespan does), are replaced when
    killed, dead or past ``max_tasks`` requests, and are all stopped by ``close()``.
    """

    def __init__(self, size: int, deadline_s: float, max_tasks: int = 500, start_method: str = "forkserver") -> None:
        if size < 1:
            raise ValueError(f"solver_workers must be at least 1, got {size}")
        if not deadline_s > 0:
            raise ValueError(f"request_deadline_s must be > 0, got {deadline_s}")
        self.size = size
        self.deadline_s = deadline_s
        self.max_tasks = max_tasks
        self._context = multiprocessing.get_context(start_method)
        if start_method == "forkserver":
            self._context.set_forkserver_preload(PRELOAD)
        self._idle: queue.LifoQueue[_Worker] = queue.LifoQueue()
        self._workers: set[_Worker] = set()
        self._lock = threading.Lock()
        self._closed = False
        self.killed = 0
        """Workers killed at a deadline (for tests and logs)."""

    # --- life cycle ---

    def start(self, wait: bool = True) -> None:
        """Start every worker; with ``wait``, return when all are warm."""
        with self._lock:
            started = [self._spawn_locked() for _ in range(self.size - len(self._workers))]
        for worker in started:
            self._welcome(worker)
        if wait:
            for worker in started:
                worker.settled.wait(READY_TIMEOUT_S)

    def close(self) -> None:
        """Stop every worker (idle ones are asked, busy or stuck ones killed). Idempotent."""
        with self._lock:
            self._closed = True
            workers, self._workers = list(self._workers), set()
        for worker in workers:
            worker.stop()

    def pids(self) -> list[int]:
        with self._lock:
            return sorted(w.process.pid for w in self._workers if w.process.pid is not None)

    def _spawn_locked(self) -> _Worker:
        if self._closed:
            raise WorkerUnavailable("the service is shutting down")
        worker = _Worker(self._context)
        self._workers.add(worker)
        return worker

    def _welcome(self, worker: _Worker) -> None:
        """Put a new worker in the idle queue once it is warm (in a thread: requests keep using the others)."""

        def wait() -> None:
            try:
                ready = worker.wait_ready(READY_TIMEOUT_S)
            except (EOFError, OSError):
                ready = False
            if ready:
                self._idle.put(worker)
            else:
                logger.error("solver worker %s did not warm up (exit code %s)", worker.process.pid, worker.process.exitcode)
                worker.kill()
                with self._lock:
                    self._workers.discard(worker)
            worker.settled.set()

        threading.Thread(target=wait, name="planner-solver-start", daemon=True).start()

    def _replace(self, worker: _Worker) -> None:
        """Kill ``worker`` and start a fresh one, idle once warm."""
        worker.kill()
        with self._lock:
            self._workers.discard(worker)
            fresh = None if self._closed else self._spawn_locked()
        if fresh is not None:
            self._welcome(fresh)

    def _retire(self, worker: _Worker) -> None:
        """A worker that served max_tasks requests: stopped in the background, replaced now."""
        with self._lock:
            self._workers.discard(worker)
            fresh = None if self._closed else self._spawn_locked()
        if fresh is not None:
            self._welcome(fresh)
        threading.Thread(target=worker.stop, name="planner-solver-retire", daemon=True).start()

    # --- requests ---

    def _acquire(self, deadline: float) -> _Worker:
        while True:
            try:
                worker = self._idle.get_nowait()
            except queue.Empty:
                with self._lock:
                    spawn = len(self._workers) < self.size
                    worker = self._spawn_locked() if spawn else None
                if worker is None:
                    try:
                        worker = self._idle.get(timeout=max(0.0, deadline - time.monotonic()))
                    except queue.Empty:
                        raise WorkerUnavailable(
                            f"all {self.size} solver workers stayed busy for the whole request deadline of {self.deadline_s:g} s; retry later"
                        ) from None
            if worker.process.is_alive():
                return worker
            logger.warning("solver worker %s had died (exit code %s); replacing it", worker.process.pid, worker.process.exitcode)
            self._replace(worker)

    def run(self, task: str, *args: Any, deadline_s: float | None = None) -> Any:
        """``TASKS[task](*args)`` in a worker, within the deadline; its PlannerError re-raised here.

        Raises RequestDeadlineExceeded (the worker is killed and replaced) or WorkerUnavailable (503 both).
        """
        budget = self.deadline_s if deadline_s is None else deadline_s
        deadline = time.monotonic() + budget
        worker = self._acquire(deadline)
        try:
            if not worker.wait_ready(min(READY_TIMEOUT_S, deadline - time.monotonic())):
                self._idle.put(worker)  # still warming up: it stays in the pool
                raise WorkerUnavailable(f"no solver worker was ready within the request deadline of {budget:g} s; retry later")
            try:
                payload = _pickle((task, args))
            except Exception:
                self._idle.put(worker)
                raise
            worker.connection.send_bytes(payload)
            if not worker.connection.poll(max(0.0, deadline - time.monotonic())):
                self.killed += 1
                logger.warning("request past its %g s deadline: killing solver worker %s", budget, worker.process.pid)
                self._replace(worker)
                raise RequestDeadlineExceeded(
                    f"the computation ran past the request deadline of {budget:g} s (PLANNER_REQUEST_DEADLINE_S) and was "
                    "stopped; reduce the problem (knots, samples, toppra gridpoints, optimized_durations.max_wall_time_s)"
                )
            reply = worker.connection.recv()
        except (EOFError, OSError) as error:
            self._replace(worker)
            code = worker.process.exitcode
            raise WorkerUnavailable(
                f"the solver worker stopped unexpectedly (exit code {code}"
                f"{', killed by signal ' + str(-code) if code is not None and code < 0 else ''}); retry"
            ) from error
        worker.tasks += 1
        if worker.tasks >= self.max_tasks:
            self._retire(worker)
        else:
            self._idle.put(worker)
        return _decode(reply)


def _pickle(message: Any) -> bytes:
    from multiprocessing.reduction import ForkingPickler

    return bytes(ForkingPickler.dumps(message))


def _decode(reply: tuple) -> Any:
    status = reply[0]
    if status == "ok":
        return reply[1]
    if status == "planner_error":
        import planner.errors

        kind, message, errors = reply[1:]
        error_class = getattr(planner.errors, kind, None)
        if not (isinstance(error_class, type) and issubclass(error_class, PlannerError)):
            error_class = PlannerError
        raise error_class(message, errors=errors)
    raise RuntimeError(f"solver worker: {reply[1]}")
