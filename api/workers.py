"""Solver worker processes: the hard per-request deadline, a bounded queue, and a pool that always heals.

A solver call cannot be interrupted from Python: toppra's stages, OSQP's setup, qpOASES and matplotlib's
rendering run in C or hold the interpreter until they return. So the computations that can run long
(min-time, plots, ``enforce_limits`` QPs, plans above ``Settings.inprocess_max_*``) run in persistent
worker processes, each warmed by ``planner.qp.warm_up()`` (the QP plugins; the compiled kernels load on first use). Small plans stay in the server process: the
process hop costs about a millisecond, several times a seed plan's whole solve.

How a request is served (``SolverPool.run_async``; ``run`` is the same for a plain thread):

- **Admission.** At most ``size`` requests run and ``queue_size`` wait; one more is refused at once with
  ``SolverQueueFull`` (503, Retry-After), never parked behind the others.
- **Deadline from arrival.** A request's deadline is its arrival time (stamped by the app's first
  middleware) plus ``deadline_s``. A queued request that is still waiting then gets its 503 at that instant;
  a running one has its worker killed (SIGKILL) and replaced. Each task is given the time it has left
  (``time_budget_s``: the deadline minus now minus ``budget_margin_s``), so an anytime method can return
  its best answer before the kill.
- **No thread held while waiting.** Each worker has one driver thread in the server process (a slot) that
  sends the task, waits on the pipe and decodes the answer; the request awaits a future. A thousand queued
  requests hold no thread of the server's pool, so cheap plans never wait behind the workers.
- **A disconnected client cancels its task.** The request watches its ASGI ``receive`` channel; on
  ``http.disconnect`` the job leaves the queue, or its worker is killed and replaced.
- **Healing.** Whatever a task or the pipe raises (an exception, MemoryError, garbage, a death, a hang),
  the slot either keeps a worker it knows to be healthy or kills it and starts a replacement; an idle
  slot checks its worker every ``IDLE_CHECK_S``, so a worker that dies between requests is replaced before
  the next one arrives. A replacement that cannot start is retried with back-off and the slot reported
  down: ``status()`` feeds ``/healthz``. A task whose worker dies under it runs once more on a fresh worker; if that
  one dies too, the input itself kills the solver (a native crash, memory): the answer is ``InputCrashedSolver`` (422).

Workers come from a ``forkserver`` that has imported the planner once, so a replacement is ready in
about 0.1-0.3 s (a fork plus the warm-up) rather than the seconds of a fresh interpreter. ``join`` after
``kill`` collects the exit status, so no zombie is left.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from typing import Any

from planner import PlannerError, SolverTimeout
from planner.errors import InputCrashedSolver

logger = logging.getLogger("api.workers")

READY_TIMEOUT_S = 60.0
"""Longest wait for a new worker's warm-up (a fresh forkserver imports the planner first)."""
PRELOAD = [
    "api.workers",
    "planner.min_time",
    "planner.plot",
    "toppra.algorithm",
    "toppra.constraint",
    "ruckig",
    "matplotlib.figure",
    "matplotlib.backends.backend_agg",
    "planner.task.plot",
    "planner.task.min_time",
    "planner.batching",
]
"""Imported once by the forkserver, so every worker starts with the peers loaded: a fresh worker's first
TOPP-RA or plot would otherwise spend most of a second importing toppra or matplotlib (the server process
itself never imports them)."""
STOP_TIMEOUT_S = 2.0
"""A worker asked to stop gets this long before it is killed."""
IDLE_CHECK_S = 0.1
"""An idle slot checks that its worker is alive (and its pipe quiet) this often."""
RESPAWN_BACKOFF_S = (0.5, 1.0, 2.0, 5.0, 10.0)
"""Waits before retrying a replacement that failed to start (then the last one, repeatedly)."""
EXPIRY_GRACE_S = 2.0
"""After its deadline, how long a request waits for its slot to report the kill before giving up on it."""
WORKER_NICENESS = 5
"""Default CPU niceness of the solver workers (``Settings.solver_worker_nice``): when the server process has
cheap plans to answer, the kernel gives it the cores first (about 3:1 against a busy worker); alone, a worker
still gets a whole core."""
ARRIVAL_KEY = "planner.arrival_s"
"""ASGI scope key holding ``time.monotonic()`` at the request's arrival (set by ``api.app``'s middleware)."""


def budget_margin_s(deadline_s: float) -> float:
    """Time kept back from a task's budget [s] for what follows the budgeted work (the last round's checks, the
    answer's serialization and transfer): a quarter of the deadline, in [0.25, 2] s."""
    return min(2.0, max(0.25, 0.25 * deadline_s))


class WorkerUnavailable(SolverTimeout):
    """No solver worker could serve the request: the deadline passed waiting for one, or it died. 503."""

    kind = "worker_unavailable"


class SolverQueueFull(WorkerUnavailable):
    """Every solver worker is busy and the queue of waiting requests is full. 503 at once."""

    kind = "solver_queue_full"


class RequestDeadlineExceeded(SolverTimeout):
    """The request ran past its hard deadline; its worker was killed. 503."""

    kind = "request_deadline"


class ServiceStarting(WorkerUnavailable):
    """The server process is still warming up (compiled kernels, solver workers) and its request's deadline passed waiting. 503."""

    kind = "service_starting"


class RequestCancelled(WorkerUnavailable):
    """The client went away; its task was dropped from the queue or its worker killed."""

    kind = "request_cancelled"


# --- tasks: run inside a worker, named in the message so that only these can be called ---


def _plan(problem, time_budget_s: float | None = None) -> bytes:
    """The response as JSON bytes: serialized here, a large plan crosses the process boundary as one
    buffer (10k knots x 7 joints: pickling the dict of arrays there and back cost ~40 ms, more than
    the solve)."""
    import planner
    from api.responses import dumps

    return dumps(planner.solve_problem(problem))


def _min_time(request, time_budget_s: float | None = None) -> bytes:
    from api.responses import dumps
    from planner.min_time import solve_min_time

    return dumps(solve_min_time(request, time_budget_s=time_budget_s))


def _plot(kind: str, body: dict, fmt: str, jerk: bool, time_budget_s: float | None = None) -> bytes:
    from planner import plot

    if kind == "min-time":
        return plot.min_time_figure(body, fmt)
    return plot.plan_figure(body, fmt, jerk=jerk)


def _task_plan(request, time_budget_s: float | None = None) -> bytes:
    from api.responses import dumps
    from planner.task import solve_task_plan

    return dumps(solve_task_plan(request).response())


def _task_min_time(request, time_budget_s: float | None = None) -> bytes:
    from api.responses import dumps
    from planner.task.min_time import solve_task_min_time

    return dumps(solve_task_min_time(request, time_budget_s=time_budget_s))


def _task_plot(request, fmt: str, time_budget_s: float | None = None) -> bytes:
    from planner.task.plot import task_plan_figure

    return task_plan_figure(request, fmt)


def _batch_chunk(kind: str, fields: tuple[str, ...] | None, items: list, time_budget_s: float | None = None):
    """``planner.batching.run_chunk`` of one chunk of POST /v1/batch [(default id, body), ...], starting no item past
    the pool's budget [s]; its ChunkOutput (the items as JSON lines)."""
    from planner.batching import run_chunk

    return run_chunk(kind, fields, items, None if time_budget_s is None else time.time() + time_budget_s)


def _sleep(seconds: float, time_budget_s: float | None = None) -> float:
    """A task that only takes time (tests of the deadline machinery)."""
    time.sleep(seconds)
    return seconds


def _budget(time_budget_s: float | None = None) -> float | None:
    """The budget the task was given (tests of the budget passing)."""
    return time_budget_s


class _Unpicklable:
    def __reduce__(self):
        raise TypeError("this object refuses to be pickled")


_PIPE = None
"""Inside a worker: its end of the pipe (set by ``_serve``; only ``_misbehave`` writes to it directly)."""
_SEQUENCE = None
"""Inside a worker: the sequence number of the message being answered."""


def _misbehave(kind: str, time_budget_s: float | None = None) -> Any:
    """FOR THE FAULT-INJECTION TESTS ONLY (tests/api/test_pool_faults.py): fail inside the worker in one way.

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
        _PIPE.send_bytes(b"not a pickle")
        return "after the garbage"
    if kind == "extra_reply":
        _PIPE.send((_SEQUENCE, "ok", "first answer"))
        return "second answer"
    raise ValueError(f"unknown kind {kind!r}")


TASKS: dict[str, Callable[..., Any]] = {
    "plan": _plan,
    "min_time": _min_time,
    "plot": _plot,
    "task_plan": _task_plan,
    "task_min_time": _task_min_time,
    "task_plot": _task_plot,
    "batch_chunk": _batch_chunk,
    "sleep": _sleep,
    "budget": _budget,
    "misbehave": _misbehave,
}


def _pickle(message: Any) -> memoryview:
    """The pickle of ``message``, as the buffer it was written to (not copied: a plan's answer can be 100 MB)."""
    from multiprocessing.reduction import ForkingPickler

    return ForkingPickler.dumps(message)


def _reply_for(name: str, args: tuple, budget: float | None) -> tuple[tuple, bool]:
    """((status, ...), exit_after) for one task: its answer or its failure, never an exception."""
    try:
        return ("ok", TASKS[name](*args, time_budget_s=budget)), False
    except PlannerError as error:
        return ("planner_error", type(error).__name__, error.message, error.errors), False
    except MemoryError as error:  # the heap may be left fragmented or huge: answer, then make way for a fresh worker
        return ("exhausted", f"the solver worker ran out of memory ({error or 'MemoryError'})"), True
    except Exception as error:  # an unexpected failure: the server logs it and answers 500
        return ("exception", f"{type(error).__name__}: {error}"), False
    except BaseException as error:  # KeyboardInterrupt, SystemExit, GeneratorExit...: the worker's state is unknown
        return ("fatal", f"{type(error).__name__}: {error}"), True


def _serve(connection, niceness: int = 0) -> None:
    """Worker main loop: warm up, say ready, then answer (seq, task, args, budget) messages until None or EOF.

    Every message gets exactly one reply (seq, status, ...); a worker that cannot read its request or send
    its reply, or whose task ran out of memory or raised a BaseException, exits after it and the server
    replaces it."""
    global _PIPE, _SEQUENCE
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle; it stops the workers
    if niceness:
        with contextlib.suppress(OSError):
            os.nice(niceness)
    from planner.qp import warm_up

    # the QP plugins only: the compiled kernels (planner.plan.warm_kernels) load on a worker's first use of them, from the cache
    # the server's own warm-up filled; most workers never need them (the server process runs the small plans that do), and
    # loading them here (or in the forkserver) pushed a fresh worker's first heavy request past a short deadline
    warm_up()
    _PIPE = connection
    connection.send(("ready", os.getpid()))
    while True:
        try:
            message = connection.recv()
        except BaseException:  # EOF (the server is gone) or a request it cannot read: exit, be replaced
            return
        if message is None:
            return
        try:
            _SEQUENCE, name, args, budget = message
            reply, exit_after = _reply_for(name, args, budget)
        except BaseException as error:  # a malformed message
            reply, exit_after = ("exception", f"malformed task message: {type(error).__name__}"), True
        try:
            payload = _pickle((_SEQUENCE, *reply))
        except MemoryError:
            payload, exit_after = _pickle((_SEQUENCE, "exhausted", "the solver worker ran out of memory sending its answer")), True
        except BaseException as error:  # an answer that cannot be pickled: say so instead
            payload = _pickle((_SEQUENCE, "exception", f"cannot send the result: {type(error).__name__}: {error}"))
        try:
            connection.send_bytes(payload)
        except BaseException:
            return
        if exit_after:
            return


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

    def __init__(self, context, niceness: int = 0) -> None:
        parent_end, child_end = context.Pipe(duplex=True)
        try:
            self.process = context.Process(target=_serve, args=(child_end, niceness), name="planner-solver", daemon=True)
            with _main_module_hidden():
                self.process.start()
        except BaseException:
            parent_end.close()
            raise
        finally:
            child_end.close()
        self.connection = parent_end
        self.tasks = 0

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


class _Job:
    """One request for a worker: the task, its absolute deadline (monotonic s) and the future of its answer."""

    def __init__(self, task: str, args: tuple, deadline: float) -> None:
        self.task, self.args, self.deadline = task, args, deadline
        self.future: concurrent.futures.Future = concurrent.futures.Future()
        self.state = "queued"  # -> running -> done (or back to queued once); changed under the pool's lock
        self.slot: _Slot | None = None
        self.cancel_reason: str | None = None
        self.deaths = 0
        """Workers that died under this job: the first death requeues it (tasks are pure computations), the second is the
        input's own failure (InputCrashedSolver, 422)."""

    def settle(self, result: Any = None, error: BaseException | None = None) -> None:
        """Give the job its answer or error; the first call wins."""
        with contextlib.suppress(concurrent.futures.InvalidStateError):
            if error is not None:
                self.future.set_exception(error)
            else:
                self.future.set_result(result)


class _Broken(Exception):
    """The worker can no longer be trusted: kill it and start a replacement. ``error`` is the job's answer;
    ``died``: the worker died under the task (not killed by us), so the job may be run once more."""

    def __init__(self, error: BaseException, died: bool = False) -> None:
        super().__init__(str(error))
        self.error, self.died = error, died


def _input_crashed(code: int | None) -> InputCrashedSolver:
    """The error of a task whose worker died under it twice (exit code ``code`` of the second): 422, no retry."""
    how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return InputCrashedSolver(
        f"the input made the solver process die ({how}) on two fresh solver workers, so sending it again fails the same way: check "
        "the robot model (a URDF's size, depth and link and joint counts: GET /v1/limits) and the problem's size (knots, joints, samples)"
    )


class _NotDelivered(Exception):
    """The task never reached the worker (it had died): the job goes back to the queue, the worker is replaced."""


class _Slot:
    """One place in the pool: a driver thread that keeps a warm worker there and feeds it jobs one at a time.

    state: warming (a worker is starting), idle, busy, down (a replacement failed to start; retrying)."""

    def __init__(self, pool: SolverPool, index: int) -> None:
        self.pool, self.index = pool, index
        self.worker: _Worker | None = None
        self.state = "warming"
        self.failures = 0
        self.sequence = 0
        self.settled = threading.Event()
        """Set after the first warm-up attempt (success or not): ``SolverPool.start(wait=True)`` waits on it."""
        self.thread = threading.Thread(target=self._drive, name=f"planner-solver-slot-{index}", daemon=True)

    # --- the driver thread ---

    def _drive(self) -> None:
        pool = self.pool
        while not pool._closed:
            try:
                if self.worker is None or not self.worker.idle_and_healthy():
                    if self.worker is not None:
                        logger.warning(
                            "solver worker %s had died or written to its pipe while idle (exit code %s); replacing it",
                            self.worker.process.pid,
                            self.worker.process.exitcode,
                        )
                    self._start_worker()
                    continue
                job = pool._next_job(self)
                if job is not None:
                    self._serve_job(job)
            except BaseException:  # the driver must never stop: log, drop the worker, go on
                logger.exception("solver slot %s: unexpected failure; replacing its worker", self.index)
                self._drop_worker()
                time.sleep(IDLE_CHECK_S)
        self._drop_worker(gracefully=True)
        self._set_state("down")

    def _start_worker(self) -> None:
        """Replace the slot's worker by a fresh warm one; on failure, mark the slot down and wait (back-off)."""
        self._drop_worker()
        self._set_state("warming")
        try:
            self.worker = _Worker(self.pool._context, self.pool.niceness)
            ready = self.worker.wait_ready(READY_TIMEOUT_S)
            reason = None if ready else f"it did not warm up (exit code {self.worker.process.exitcode})"
        except BaseException as error:
            ready, reason = False, f"{type(error).__name__}: {error}"
        if ready:
            self.failures = 0
            self._set_state("idle")
            self.settled.set()
            return
        self._drop_worker()
        self._set_state("down")
        self.settled.set()
        wait = RESPAWN_BACKOFF_S[min(self.failures, len(RESPAWN_BACKOFF_S) - 1)]
        self.failures += 1
        if not self.pool._closed:
            self.pool._log_once(f"spawn:{reason}", logging.ERROR, f"solver worker could not be started ({reason}); retrying in {wait:g} s")
            self.pool._sleep(wait)

    def _drop_worker(self, gracefully: bool = False) -> None:
        worker, self.worker = self.worker, None
        if worker is not None:
            worker.stop() if gracefully else worker.kill()

    def _set_state(self, state: str) -> None:
        with self.pool._lock:
            self.state = state
            self.pool._changed.notify_all()

    def _serve_job(self, job: _Job) -> None:
        """Run one job on this slot's worker; afterwards the slot holds a worker known to be idle and healthy, or none."""
        pool, worker = self.pool, self.worker
        outcome: dict = {"error": WorkerUnavailable("the solver worker failed; retry")}
        not_run: BaseException | None = None  # the job's error if it cannot be run again
        try:
            if not worker.idle_and_healthy():
                raise _NotDelivered
            outcome = self._exchange(worker, job)
        except _NotDelivered:
            self._drop_worker()
            outcome = {}
        except _Broken as broken:
            outcome = {"error": broken.error}
            if broken.died and job.deaths == 0:  # a worker killed from outside (OOM killer, an operator): run it once more
                job.deaths += 1
                logger.warning(
                    "solver worker %s died under a task (exit code %s); running the task once more on a fresh worker",
                    worker.process.pid,
                    worker.process.exitcode,
                )
                outcome, not_run = {}, broken.error
            elif broken.died and not pool._closed and worker.process.exitcode is not None:  # a second fresh worker died on it: the input's fault
                logger.warning(
                    "solver worker %s died under the same task again (exit code %s): answered as the input's error",
                    worker.process.pid,
                    worker.process.exitcode,
                )
                outcome = {"error": _input_crashed(worker.process.exitcode)}
            self._drop_worker()
        except BaseException as error:  # a failure of the exchange itself: the pipe's state is unknown
            logger.exception("solver slot %s: the exchange with worker %s failed", self.index, worker.process.pid)
            outcome = {"error": WorkerUnavailable(f"the solver worker failed ({type(error).__name__}); retry")}
            self._drop_worker()
        finally:
            with pool._lock:
                cancelled = job.cancel_reason
                requeue = not outcome and cancelled is None and not pool._closed and job.deadline > time.monotonic()
                if requeue:  # the task never reached a worker: first in line for the next one
                    job.state, job.slot = "queued", None
                    pool._queue.appendleft(job)
                else:
                    job.state = "done"
            if cancelled is not None and self.worker is worker:  # cancel() killed it: whatever was read, it is gone
                self._drop_worker()
            elif self.worker is worker:
                worker.tasks += 1
                if worker.tasks >= pool.max_tasks:  # retired: stopped in the background, replaced by the loop now
                    self.worker = None
                    threading.Thread(target=worker.stop, name="planner-solver-retire", daemon=True).start()
            with pool._lock:
                self.state = "idle" if self.worker is not None else "warming"
                pool._changed.notify_all()
            if not requeue:
                if not outcome:
                    outcome = {
                        "error": RequestCancelled(f"the request was cancelled ({cancelled})") if cancelled else not_run or pool._queue_timeout()
                    }
                job.settle(**outcome)

    def _exchange(self, worker: _Worker, job: _Job) -> dict:
        """Send the job, wait for its answer until the deadline; {"result": ...} or {"error": ...} for the job.

        Raises _Broken when the worker must be replaced (the job's error inside), _NotDelivered when the
        task could not be sent."""
        self.sequence += 1
        budget = job.deadline - time.monotonic() - budget_margin_s(self.pool.deadline_s)
        try:
            payload = _pickle((self.sequence, job.task, job.args, max(0.0, budget)))
        except Exception as error:  # nothing was sent: the worker is untouched
            return {"error": RuntimeError(f"cannot send the task to a solver worker: {type(error).__name__}: {error}")}
        try:
            worker.connection.send_bytes(payload)
        except (BrokenPipeError, ConnectionResetError, EOFError) as error:  # it had died: the task never started
            raise _NotDelivered from error
        except BaseException as error:  # part of the message may be in the pipe
            raise _Broken(WorkerUnavailable(f"the task could not be sent to the solver worker ({type(error).__name__}); retry")) from error
        if not worker.connection.poll(max(0.0, job.deadline - time.monotonic())):
            self.pool.killed += 1
            logger.warning("request past its %g s deadline: killing solver worker %s", self.pool.deadline_s, worker.process.pid)
            raise _Broken(
                RequestDeadlineExceeded(
                    f"the computation ran past the request deadline of {self.pool.deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S) and was "
                    "stopped; reduce the problem (knots, samples, toppra gridpoints, optimized_durations.max_wall_time_s)"
                )
            )
        try:
            reply = worker.connection.recv()
        except (EOFError, OSError) as error:
            raise _Broken(self._stopped_error(worker, job), died=job.cancel_reason is None) from error
        except BaseException as error:  # MemoryError, an unreadable pickle...: the pipe is no longer in step
            logger.error("solver worker %s: its answer could not be read (%s: %s); replacing it", worker.process.pid, type(error).__name__, error)
            raise _Broken(WorkerUnavailable(f"the solver worker's answer could not be received ({type(error).__name__}); retry")) from error
        return self._decode(worker, reply)

    def _stopped_error(self, worker: _Worker, job: _Job) -> WorkerUnavailable:
        if job.cancel_reason is not None:
            return RequestCancelled(f"the request was cancelled ({job.cancel_reason}); its worker was stopped")
        with contextlib.suppress(BaseException):
            worker.process.join(timeout=0.5)
        code = worker.process.exitcode
        return WorkerUnavailable(
            f"the solver worker stopped unexpectedly (exit code {code}"
            f"{', killed by signal ' + str(-code) if code is not None and code < 0 else ''}); retry"
        )

    def _decode(self, worker: _Worker, reply: Any) -> dict:
        """The job's outcome from a reply (seq, status, ...); _Broken for a reply out of step or unknown."""
        if not (isinstance(reply, tuple) and len(reply) >= 2 and reply[0] == self.sequence):
            logger.error("solver worker %s answered out of step or unreadably (%.80r); replacing it", worker.process.pid, reply)
            raise _Broken(WorkerUnavailable("the solver worker answered garbage; it was replaced, retry"))
        status, rest = reply[1], reply[2:]
        if status == "ok" and len(rest) == 1:
            return {"result": rest[0]}
        if status == "planner_error" and len(rest) == 3:
            import planner.errors

            kind, message, errors = rest
            error_class = getattr(planner.errors, str(kind), None)
            if not (isinstance(error_class, type) and issubclass(error_class, PlannerError)):
                error_class = PlannerError
            return {"error": error_class(str(message), errors=list(errors))}
        if status == "exception" and len(rest) == 1:
            return {"error": RuntimeError(f"solver worker: {rest[0]}")}
        if status in ("exhausted", "fatal") and len(rest) == 1:
            logger.error("solver worker %s: %s; replacing it", worker.process.pid, rest[0])
            raise _Broken(
                WorkerUnavailable(
                    f"{rest[0]}; it was replaced, retry"
                    if status == "exhausted"
                    else f"the solver worker stopped ({rest[0]}); it was replaced, retry"
                )
            )
        logger.error("solver worker %s answered an unknown reply (%.80r); replacing it", worker.process.pid, reply)
        raise _Broken(WorkerUnavailable("the solver worker answered garbage; it was replaced, retry"))


class SolverPool:
    """``size`` worker slots and a queue of at most ``queue_size`` waiting jobs (default 8 per worker).

    ``await run_async(task, *args, arrival=, receive=)`` (the routes) or ``run(task, *args)`` (a thread)
    answers ``TASKS[task](*args, time_budget_s=...)`` by the deadline or raises a 503 error (SolverTimeout).
    Slots start on first use (``start()`` starts them all, as the app's lifespan does) and are all
    stopped by ``close()``.
    """

    def __init__(
        self,
        size: int,
        deadline_s: float,
        max_tasks: int = 500,
        start_method: str = "forkserver",
        queue_size: int | None = None,
        niceness: int = WORKER_NICENESS,
    ) -> None:
        if size < 1:
            raise ValueError(f"solver_workers must be at least 1, got {size}")
        if not deadline_s > 0:
            raise ValueError(f"request_deadline_s must be > 0, got {deadline_s}")
        self.size = size
        self.deadline_s = deadline_s
        self.max_tasks = max_tasks
        self.niceness = niceness
        self.queue_size = 8 * size if queue_size is None else queue_size
        if self.queue_size < 0:
            raise ValueError(f"solver_queue_size must be >= 0, got {self.queue_size}")
        self._context = multiprocessing.get_context(start_method)
        if start_method == "forkserver":
            self._context.set_forkserver_preload(PRELOAD)
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        """Notified when a job is queued, a slot changes state, or the pool closes."""
        self._queue: collections.deque[_Job] = collections.deque()
        self._slots: list[_Slot] = []
        self._closed = False
        self._logged: dict[str, float] = {}
        self.killed = 0
        """Workers killed at a deadline (for tests and logs)."""

    # --- life cycle ---

    def start(self, wait: bool = True) -> None:
        """Start every slot's worker; with ``wait``, return when each has warmed up (or failed to once)."""
        slots = self._ensure_started()
        if wait:
            for slot in slots:
                slot.settled.wait(READY_TIMEOUT_S)

    def _ensure_started(self) -> list[_Slot]:
        with self._lock:
            if self._closed:
                raise WorkerUnavailable("the service is shutting down; retry")
            if not self._slots:
                self._slots = [_Slot(self, index) for index in range(self.size)]
                for slot in self._slots:
                    slot.thread.start()
            return list(self._slots)

    def close(self) -> None:
        """Stop every worker (idle ones are asked, busy or starting ones killed); queued jobs get 503. Idempotent."""
        with self._lock:
            self._closed = True
            queued, self._queue = list(self._queue), collections.deque()
            slots = list(self._slots)
            for job in queued:
                job.state = "done"
            for slot in slots:
                if slot.state in ("busy", "warming") and slot.worker is not None:
                    with contextlib.suppress(BaseException):
                        slot.worker.process.kill()
            self._changed.notify_all()
        for job in queued:
            job.settle(error=WorkerUnavailable("the service is shutting down; retry"))
        for slot in slots:
            slot.thread.join(timeout=STOP_TIMEOUT_S + 10)

    def pids(self) -> list[int]:
        """Process ids of the slots' current workers (warming ones included)."""
        with self._lock:
            workers = [slot.worker for slot in self._slots if slot.worker is not None]
        return sorted(w.process.pid for w in workers if w.process.pid is not None)

    def status(self) -> dict:
        """{size, alive, busy, warming, down, queued, queue_size, started}: the pool's strength, for /healthz."""
        with self._lock:
            states = collections.Counter(slot.state for slot in self._slots)
            return {
                "size": self.size,
                "alive": states["idle"] + states["busy"],
                "busy": states["busy"],
                "warming": states["warming"],
                "down": states["down"],
                "queued": len(self._queue),
                "queue_size": self.queue_size,
                "started": bool(self._slots),
            }

    def _sleep(self, seconds: float) -> None:
        """Sleep ``seconds``, or less if the pool closes."""
        until = time.monotonic() + seconds
        with self._lock:
            while not self._closed and time.monotonic() < until:
                self._changed.wait(until - time.monotonic())

    def _log_once(self, cause: str, level: int, message: str, every_s: float = 60.0) -> None:
        """Log ``message`` once per ``cause`` per ``every_s`` (a failing spawn would otherwise log per attempt)."""
        now = time.monotonic()
        with self._lock:
            if now - self._logged.get(cause, -1e9) < every_s:
                return
            self._logged[cause] = now
        logger.log(level, message)

    # --- jobs ---

    def _next_job(self, slot: _Slot) -> _Job | None:
        """The oldest queued job still within its deadline (now running on ``slot``), or None after IDLE_CHECK_S."""
        expired = []
        with self._lock:
            job = None
            if not self._queue and not self._closed:
                self._changed.wait(IDLE_CHECK_S)
            now = time.monotonic()
            while self._queue and not self._closed:
                candidate = self._queue.popleft()
                if candidate.deadline <= now:
                    candidate.state = "done"
                    expired.append(candidate)
                    continue
                job = candidate
                job.state, job.slot, slot.state = "running", slot, "busy"
                break
        for stale in expired:
            stale.settle(error=self._queue_timeout())
        return job

    def _queue_timeout(self) -> WorkerUnavailable:
        """The error of a job that waited for a worker until its deadline."""
        down = sum(slot.state == "down" for slot in self._slots)  # read without the lock: a message, not a decision
        if down == self.size:
            return WorkerUnavailable(
                f"no solver worker could be started within the request deadline of {self.deadline_s:g} s (GET /healthz shows the pool); retry later"
            )
        return WorkerUnavailable(f"all {self.size} solver workers stayed busy for the whole request deadline of {self.deadline_s:g} s; retry later")

    def _deadline_error(self) -> RequestDeadlineExceeded:
        return RequestDeadlineExceeded(
            f"the computation ran past the request deadline of {self.deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S) and was stopped"
        )

    def submit(self, task: str, args: tuple, deadline: float) -> _Job:
        """Queue a job, or raise SolverQueueFull at once when ``size`` run and ``queue_size`` wait already."""
        if task not in TASKS:
            raise KeyError(f"unknown solver task {task!r}")
        self._ensure_started()
        with self._lock:
            if self._closed:
                raise WorkerUnavailable("the service is shutting down; retry")
            running = sum(slot.state == "busy" for slot in self._slots)
            if len(self._queue) + running >= self.size + self.queue_size:
                raise SolverQueueFull(
                    f"all {self.size} solver workers are busy and the queue of {self.queue_size} waiting requests "
                    "is full (PLANNER_SOLVER_WORKERS, PLANNER_SOLVER_QUEUE_SIZE); retry later"
                )
            job = _Job(task, args, deadline)
            self._queue.append(job)
            self._changed.notify_all()
        return job

    def cancel(self, job: _Job, reason: str) -> None:
        """Drop ``job``: out of the queue now, or its worker killed (its slot replaces it). No-op once done."""
        settle = False
        with self._lock:
            if job.state == "queued":
                with contextlib.suppress(ValueError):
                    self._queue.remove(job)
                job.state, settle = "done", True
            elif job.state == "running" and job.cancel_reason is None:
                job.cancel_reason = reason
                worker = job.slot.worker if job.slot is not None else None
                if worker is not None:
                    logger.info("request cancelled (%s): killing solver worker %s", reason, worker.process.pid)
                    with contextlib.suppress(BaseException):
                        worker.process.kill()
        if settle:
            job.settle(error=RequestCancelled(f"the request was cancelled ({reason}) while it waited for a solver worker"))

    def _expire(self, job: _Job) -> None:
        """At the deadline: a job still queued leaves with its 503 now (a running one is killed by its slot)."""
        with self._lock:
            if job.state != "queued":
                return
            with contextlib.suppress(ValueError):
                self._queue.remove(job)
            job.state = "done"
        job.settle(error=self._queue_timeout())

    def run(self, task: str, *args: Any, deadline_s: float | None = None) -> Any:
        """``TASKS[task](*args)`` in a worker, from a plain thread, within ``deadline_s`` (default the pool's) from now.

        Raises the task's PlannerError, RequestDeadlineExceeded or WorkerUnavailable (503 both)."""
        deadline = time.monotonic() + (self.deadline_s if deadline_s is None else deadline_s)
        job = self.submit(task, args, deadline)
        try:
            return job.future.result(timeout=max(0.0, deadline - time.monotonic()))
        except concurrent.futures.TimeoutError:
            self._expire(job)
        try:
            return job.future.result(timeout=EXPIRY_GRACE_S)
        except concurrent.futures.TimeoutError:
            self.cancel(job, "past its deadline")
            raise self._deadline_error() from None

    async def run_async(self, task: str, *args: Any, arrival: float | None = None, receive: Callable[[], Awaitable[dict]] | None = None) -> Any:
        """``TASKS[task](*args)`` in a worker, awaited without holding a thread, answered by ``arrival + deadline_s``.

        ``arrival``: ``time.monotonic()`` when the request arrived (default now). ``receive``: the request's
        ASGI receive channel, watched for ``http.disconnect`` (then the job is cancelled)."""
        deadline = (time.monotonic() if arrival is None else arrival) + self.deadline_s
        job = self.submit(task, args, deadline)
        answer = asyncio.wrap_future(job.future)
        answer.add_done_callback(_retrieve)
        gone = asyncio.ensure_future(_client_gone(receive)) if receive is not None else None
        try:
            while not answer.done():
                waiting = {answer} if gone is None else {answer, gone}
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                await asyncio.wait(waiting, timeout=remaining, return_when=asyncio.FIRST_COMPLETED)
                if gone is not None and gone.done() and not answer.done():
                    if not gone.cancelled() and gone.exception() is None:
                        self.cancel(job, "the client disconnected")
                        raise RequestCancelled("the client disconnected; its computation was stopped")
                    gone = None  # the channel failed: stop watching it, keep waiting
            if not answer.done():
                self._expire(job)
                await asyncio.wait({answer}, timeout=EXPIRY_GRACE_S)
                if not answer.done():
                    self.cancel(job, "past its deadline")
                    raise self._deadline_error()
            return answer.result()
        except asyncio.CancelledError:
            self.cancel(job, "the request task was cancelled")
            raise
        finally:
            if gone is not None:
                gone.cancel()


def _retrieve(future: asyncio.Future) -> None:
    """Mark an abandoned answer's exception as seen (no 'exception was never retrieved' noise)."""
    if not future.cancelled():
        future.exception()


async def _client_gone(receive: Callable[[], Awaitable[dict]]) -> None:
    """Return when the ASGI channel says ``http.disconnect`` (the body has been read: nothing else comes)."""
    while True:
        message = await receive()
        if message.get("type") == "http.disconnect":
            return
        await asyncio.sleep(0.05)  # a server that answers other messages at once: do not spin
