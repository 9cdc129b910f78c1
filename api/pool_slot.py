"""One place of the solver pool (``api.pool``): a driver thread that keeps a warm worker there and feeds it jobs.

The slot is where the pool heals. Whatever a task or the pipe raises (an exception, MemoryError, garbage, a death,
a hang), the slot either keeps a worker it knows to be healthy or kills it and starts a replacement; an idle slot
checks its worker every ``IDLE_CHECK_S``, so a worker that dies between requests is replaced before the next one
arrives. A replacement that cannot start is retried with back-off (``RESPAWN_BACKOFF_S``) and the slot reported
``down``. A job whose worker dies under it runs once more on a fresh worker; if that one dies too, the input itself
kills the solver (a native crash, memory): the answer is ``InputCrashedSolver`` (422).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import threading
import time
from typing import Any

import planner.errors
from api.worker_process import READY_TIMEOUT_S, WorkerProcess, pickled
from planner.errors import InputCrashedSolver, PlannerError, RequestCancelled, RequestDeadlineExceeded, WorkerUnavailable

logger = logging.getLogger("api.pool")

IDLE_CHECK_S = 0.1
"""An idle slot checks that its worker is alive (and its pipe quiet) this often."""
RESPAWN_BACKOFF_S = (0.5, 1.0, 2.0, 5.0, 10.0)
"""Waits before retrying a replacement that failed to start (then the last one, repeatedly)."""


class Job:
    """One request for a worker: the task, its absolute deadline (monotonic s) and the future of its answer."""

    def __init__(self, task: str, args: tuple, deadline: float) -> None:
        self.task, self.args, self.deadline = task, args, deadline
        self.future: concurrent.futures.Future = concurrent.futures.Future()
        self.state = "queued"  # -> running -> done (or back to queued once); changed under the pool's lock
        self.slot: Slot | None = None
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


class Slot:
    """One place in the pool: a driver thread that keeps a warm worker there and feeds it jobs one at a time.

    state: warming (a worker is starting), idle, busy, down (a replacement failed to start; retrying)."""

    def __init__(self, pool, index: int) -> None:
        """``pool``: the api.pool.SolverPool it belongs to (its lock, queue, task table and settings)."""
        self.pool, self.index = pool, index
        self.worker: WorkerProcess | None = None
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
            self.worker = WorkerProcess(self.pool._context, self.pool.tasks, self.pool.niceness)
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

    def _serve_job(self, job: Job) -> None:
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

    def _exchange(self, worker: WorkerProcess, job: Job) -> dict:
        """Send the job, wait for its answer until the deadline; {"result": ...} or {"error": ...} for the job.

        Raises _Broken when the worker must be replaced (the job's error inside), _NotDelivered when the
        task could not be sent."""
        self.sequence += 1
        budget = self.pool.budget_s(job.deadline)
        try:
            payload = pickled((self.sequence, job.task, job.args, max(0.0, budget)))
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

    def _stopped_error(self, worker: WorkerProcess, job: Job) -> WorkerUnavailable:
        if job.cancel_reason is not None:
            return RequestCancelled(f"the request was cancelled ({job.cancel_reason}); its worker was stopped")
        with contextlib.suppress(BaseException):
            worker.process.join(timeout=0.5)
        code = worker.process.exitcode
        return WorkerUnavailable(
            f"the solver worker stopped unexpectedly (exit code {code}"
            f"{', killed by signal ' + str(-code) if code is not None and code < 0 else ''}); retry"
        )

    def _decode(self, worker: WorkerProcess, reply: Any) -> dict:
        """The job's outcome from a reply (seq, status, ...); _Broken for a reply out of step or unknown."""
        if not (isinstance(reply, tuple) and len(reply) >= 2 and reply[0] == self.sequence):
            logger.error("solver worker %s answered out of step or unreadably (%.80r); replacing it", worker.process.pid, reply)
            raise _Broken(WorkerUnavailable("the solver worker answered garbage; it was replaced, retry"))
        status, rest = reply[1], reply[2:]
        if status == "ok" and len(rest) == 1:
            return {"result": rest[0]}
        if status == "planner_error" and len(rest) == 3:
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
